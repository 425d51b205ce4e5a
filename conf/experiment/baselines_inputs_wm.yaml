# @package _global_
# The baselines study (python -m bench.baselines), Van der Pol and the reversed Duffing oscillator driven by multisines: wm over three prior bounds (chosen by validation); 5 seeds.
defaults:
  - baselines_data
  - override /method: wm
experiment: baselines
hydra:
  sweeper:
    params:
      system: vanderpol,duffing
      input: multisine
      noise: 0,0.1
      gamma: 3,30,300
      seed: 0,1,2,3,4
