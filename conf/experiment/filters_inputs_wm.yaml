# @package _global_
# The learned-filters study (python -m bench.filters), Van der Pol and the reversed Duffing oscillator driven by multisines: wm on the task's fixed filter over three prior bounds (chosen by validation); 5 seeds.
defaults:
  - baselines_data
  - override /method: wm
experiment: filters
hydra:
  sweeper:
    params:
      system: vanderpol,duffing
      input: multisine
      kkl.input_mode: filter
      gamma: 3,30,300
      seed: 0,1,2,3,4
