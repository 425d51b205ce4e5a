# input=square (bench/data/inputs.py: the keys and their defaults)
_target_: bench.data.inputs.SquareInput
