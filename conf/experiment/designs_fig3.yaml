# @package _global_
# The designs on the Fig. 3 protocol: trained without noise, tested in noisy environments
# (one network per design, gamma and seed, evaluated at every test sigma), 5 seeds.
defaults:
  - paper_data
  - override /method: wm
experiment: designs_fig3
noise: 0.0
data:
  val_split: blocks  # held-out time blocks of the training trajectory, not the paper's instants
lipschitz:
  exact: false  # lip_exact off: 560 networks would add about two minutes to the study's budget
hydra:
  sweeper:
    params:
      method: wm,sn,orth,aol
      gamma: 1,3,10,30,100,300,1000
      test_noise: 0.1,0.3,1,3,10
      seed: 0,1,2,3,4
