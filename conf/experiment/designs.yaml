# @package _global_
# The Lipschitz designs side by side (not in the paper): wm, sn, orth and aol at the same prior
# bound gamma, on the Fig. 2 protocol (training noise sigma = test noise), 5 seeds.
# python -m bench.designs runs it with designs_fig3.yaml and writes results/designs/.
defaults:
  - paper_data
  - override /method: wm
experiment: designs
data:
  val_split: blocks  # held-out time blocks of the training trajectory, not the paper's instants
lipschitz:
  exact: false  # lip_exact off: for 560 networks it would add minutes to the study
hydra:
  sweeper:
    params:
      method: wm,sn,orth,aol
      gamma: 1,3,10,30,100,300,1000
      noise: 1,5,10
      seed: 0,1,2,3,4
