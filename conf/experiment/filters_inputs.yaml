# @package _global_
# The learned-filters study (python -m bench.filters), Van der Pol and the reversed Duffing oscillator driven by multisines: the mlp on the task's fixed filter; 5 seeds.
defaults:
  - baselines_data
  - override /method: mlp
experiment: filters
hydra:
  sweeper:
    params:
      system: vanderpol,duffing
      input: multisine
      kkl.input_mode: filter
      seed: 0,1,2,3,4
