# The suite's default training: the defaults of bench.training.train.TrainConfig (Adam, lr 1e-2,
# cosine-annealed to lr * 0.01 over 300 epochs, batch 64). Nothing to set here.
