# @package _global_
# The baselines study (python -m bench.baselines), Van der Pol and the reversed Duffing oscillator driven by multisines: the mlp (static and kkl.input_mode=filter); 5 seeds.
defaults:
  - baselines_data
  - override /method: mlp
experiment: baselines
hydra:
  sweeper:
    params:
      system: vanderpol,duffing
      input: multisine
      noise: 0,0.1
      kkl.input_mode: ignore,filter
      seed: 0,1,2,3,4
