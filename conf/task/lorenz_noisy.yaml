# Lorenz, the paper's protocol, trained and tested at measurement noise 0.1.
version: 1
doc: >-
  The paper's Lorenz protocol with Gaussian measurement noise of standard deviation 0.1 on every
  sample, in training and in test alike (the setting of the paper's Fig. 2 at its lowest noise).
protocol: [+experiment=paper_data, noise=0.1, test_noise=0.1]
seeds: [0, 1, 2, 3, 4]
score_states: [x1, x3]
