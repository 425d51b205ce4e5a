# @package _global_
# The learned-filters study (python -m bench.filters), Van der Pol and the reversed Duffing oscillator driven by multisines: the sequence models gru and ssm (no filter, no model); 5 seeds.
defaults:
  - baselines_data
  - override /method: gru
experiment: filters
hydra:
  sweeper:
    params:
      system: vanderpol,duffing
      input: multisine
      method: gru,ssm
      seed: 0,1,2,3,4
