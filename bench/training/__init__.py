"""The training stage: the training config's record, the plain ReLU network every neural
method exports (:mod:`bench.training.relu_net`) and the stacked training loop
(:mod:`bench.training.train`)."""
