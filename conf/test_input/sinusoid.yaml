# test_input=sinusoid: the test trajectories' input (bench/data/inputs.py)
_target_: bench.data.inputs.SinusoidInput
