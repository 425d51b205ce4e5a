# test_input=multisine: the test trajectories' input (bench/data/inputs.py)
_target_: bench.data.inputs.MultisineInput
