# @package _global_
# The label-budget study (python -m bench.labels), the paper's Lorenz, Van der Pol and the reversed Duffing oscillator: wm over three prior bounds (chosen by validation), the states of only K training
# samples kept (data.labels; null: every one); 5 seeds.
defaults:
  - labels_data
  - override /method: wm
experiment: labels
hydra:
  sweeper:
    params:
      system: lorenz,vanderpol,duffing
      gamma: 3,30,300
      data.labels: 10,30,100,300,1000,null
      seed: 0,1,2,3,4
