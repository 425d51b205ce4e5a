# test_input=zero: the test trajectories' input (bench/data/inputs.py)
_target_: bench.data.inputs.ZeroInput
