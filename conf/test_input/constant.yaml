# test_input=constant: the test trajectories' input (bench/data/inputs.py)
_target_: bench.data.inputs.ConstantInput
