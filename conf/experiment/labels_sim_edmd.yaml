# @package _global_
# The label-budget study (python -m bench.labels), the paper's Lorenz, Van der Pol and the reversed Duffing oscillator: the EDMD observer, both
# syntheses (a decay rate, an L2 gain), every label only (it identifies from whole trajectories); 5 seeds.
defaults:
  - labels_data
  - override /method: edmd
experiment: labels
hydra:
  sweeper:
    params:
      system: lorenz,vanderpol,duffing
      method.synthesis: decay,l2
      seed: 0,1,2,3,4
