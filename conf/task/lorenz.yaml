# Lorenz, the paper's protocol (Sec. IV), without measurement noise.
version: 1
doc: >-
  The paper's case study: Lorenz measured through x2, its data protocol (conf/experiment/paper_data.yaml:
  the training trajectory of 500 time units, 3 test trajectories of 60), no measurement noise in training
  or test. The observer must recover x1 and x3.
protocol: [+experiment=paper_data, noise=0, test_noise=0]
seeds: [0, 1, 2, 3, 4]
score_states: [x1, x3]
