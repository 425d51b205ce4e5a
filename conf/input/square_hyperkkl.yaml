# input=square_hyperkkl: HyperKKL's square wave, A sign(sin(w t)) without a phase (bench/data/inputs.py)
_target_: bench.data.inputs.SquareInput
phase: zero
