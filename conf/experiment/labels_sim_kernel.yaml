# @package _global_
# The label-budget study (python -m bench.labels), the paper's Lorenz, Van der Pol and the reversed Duffing oscillator: kernel KKL and kpca_kkl (learning without the state, calibrated on the labels), the states of only K training
# samples kept (data.labels; null: every one); 5 seeds.
defaults:
  - labels_data
  - override /method: kernel
experiment: labels
hydra:
  sweeper:
    params:
      system: lorenz,vanderpol,duffing
      method: kernel,kpca_kkl
      data.labels: 10,30,100,300,1000,null
      seed: 0,1,2,3,4
