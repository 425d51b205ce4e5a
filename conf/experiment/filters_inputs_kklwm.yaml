# @package _global_
# The learned-filters study (python -m bench.filters), Van der Pol and the reversed Duffing oscillator driven by multisines: kkl_learned with the Wang-Manchester map at gamma = 30 (the middle of wm's grid), the filter learned at 1e-2; 5 seeds.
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
      method.map: wm
      gamma: 30
      method.lr_filter: 0.01
      seed: 0,1,2,3,4
