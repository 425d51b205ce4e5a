# test_input=chirp: the test trajectories' input (bench/data/inputs.py)
_target_: bench.data.inputs.ChirpInput
