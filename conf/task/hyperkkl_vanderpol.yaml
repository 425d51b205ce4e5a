# HyperKKL's protocol: Van der Pol under a sinusoid, their grid, horizon and 100 test trajectories.
version: 2
doc: >-
  HyperKKL's benchmark protocol as the suite runs it (conf/experiment/hyperkkl_data.yaml: 20 training
  trajectories of 50 time units at dt = 0.05, 4000 samples, output noise of std 0.01 in training and none in
  test, 100 test trajectories, scored from t = 5) for Van der Pol under a random sinusoid, in training and in test.
protocol: [+experiment=hyperkkl, system=vanderpol_hyperkkl, input=sinusoid]
seeds: [0, 1, 2, 3, 4]
score_states: [x2]
