"""The data stage: simulate a system on the time grid (:mod:`bench.data.simulate`), measure its
output, run the KKL filter over it (:mod:`bench.data.kkl`) and cut the paper's data sets
(:mod:`bench.data.datasets`)."""
