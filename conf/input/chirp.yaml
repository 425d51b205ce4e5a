# input=chirp (bench/data/inputs.py: the keys and their defaults)
_target_: bench.data.inputs.ChirpInput
