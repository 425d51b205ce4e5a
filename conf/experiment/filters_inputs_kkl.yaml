# @package _global_
# The learned-filters study (python -m bench.filters), Van der Pol and the reversed Duffing oscillator driven by multisines: kkl_learned (map mlp) with the filter's learning rate 0 (the task's filter, kept) and 1e-2; 5 seeds.
defaults:
  - baselines_data
  - override /method: kkl_learned
experiment: filters
hydra:
  sweeper:
    params:
      system: vanderpol,duffing
      input: multisine
      kkl.input_mode: filter
      method.lr_filter: 0,0.01
      seed: 0,1,2,3,4
