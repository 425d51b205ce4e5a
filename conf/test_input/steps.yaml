# test_input=steps: the test trajectories' input (bench/data/inputs.py)
_target_: bench.data.inputs.StepsInput
