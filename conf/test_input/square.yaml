# test_input=square: the test trajectories' input (bench/data/inputs.py)
_target_: bench.data.inputs.SquareInput
