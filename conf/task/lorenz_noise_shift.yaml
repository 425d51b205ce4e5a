# Lorenz, trained without noise and tested at measurement noise 1 (the paper's Fig. 3).
version: 1
doc: >-
  The paper's Fig. 3 at test noise 1: trained on noise-free outputs, tested on outputs with Gaussian
  noise of standard deviation 1, the shift the paper's Lipschitz bound is about. Its protocol is the
  figure's own experiment file, so the paper study's wm runs are reused.
protocol: [+experiment=fig3, test_noise=1]
seeds: [0, 1, 2, 3, 4]
score_states: [x1, x3]
