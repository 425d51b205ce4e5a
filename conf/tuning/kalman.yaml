# Written by `python -m bench.tune_kalman` (rerun it rather than edit): the Kalman filters'
# process noise q per system, method and test-noise sigma, chosen on held-out seeds.
# A run with method.q=null reads the q of the nearest tabulated sigma (sigma = 0: the smallest).
q:
  duffing:
    ekf: {0.1: 1.0e-08, 0.3: 1.0e-07, 1.0: 1.0e-06, 3.0: 1.0e-05, 10.0: 0.0001}
    ukf: {0.1: 0.0, 0.3: 0.0, 1.0: 1.0e-07, 3.0: 1.0e-05, 10.0: 1.0e-05}
  lorenz:
    ekf: {0.1: 1.0e-07, 0.3: 1.0e-05, 1.0: 0.001, 3.0: 0.1, 10.0: 1.0e-08}
    ukf: {0.1: 1.0e-07, 0.3: 1.0e-06, 1.0: 0.0001, 3.0: 0.001, 10.0: 0.01}
  rossler:
    ekf: {0.1: 0.0, 0.3: 0.0, 1.0: 0.0, 3.0: 0.0, 10.0: 1.0e-05}
    ukf: {0.1: 0.0, 0.3: 0.0, 1.0: 1.0e-08, 3.0: 1.0e-07, 10.0: 1.0e-06}
  vanderpol:
    ekf: {0.1: 0.0, 0.3: 1.0e-08, 1.0: 1.0e-07, 3.0: 1.0e-06, 10.0: 1.0e-05}
    ukf: {0.1: 0.0, 0.3: 1.0e-08, 1.0: 1.0e-07, 3.0: 1.0e-07, 10.0: 1.0e-05}
search:
  criterion: lowest mean test_mse over the seeds, no run diverged
  data: conf/experiment/paper_data.yaml
  grid: [0.0, 1.0e-08, 1.0e-07, 1.0e-06, 1.0e-05, 0.0001, 0.001, 0.01, 0.1]
  noise: 0.0
  seeds: [100, 101]
  systems: [duffing, lorenz, rossler, vanderpol]
  test_noise: [0.1, 0.3, 1.0, 3.0, 10.0]
test_mse:
  duffing:
    ekf: {0.1: 6.125e-05, 0.3: 0.0004323, 1.0: 0.006541, 3.0: 0.0928, 10.0: 1.095}
    ukf: {0.1: 2.787e-05, 0.3: 0.000219, 1.0: 0.003671, 3.0: 0.06377, 10.0: 0.6554}
  lorenz:
    ekf: {0.1: 0.0006463, 0.3: 0.008284, 1.0: 0.1575, 3.0: 1.842, 10.0: 5.168}
    ukf: {0.1: 0.000612, 0.3: 0.006639, 1.0: 0.1193, 3.0: 1.066, 10.0: 2.236}
  rossler:
    ekf: {0.1: 6.228e-05, 0.3: 0.0005558, 1.0: 0.005828, 3.0: 0.06469, 10.0: 1.045}
    ukf: {0.1: 6.244e-05, 0.3: 0.0005613, 1.0: 0.006694, 3.0: 0.06665, 10.0: 0.963}
  vanderpol:
    ekf: {0.1: 1.546e-05, 0.3: 0.0001305, 1.0: 0.001442, 3.0: 0.01426, 10.0: 0.2342}
    ukf: {0.1: 1.553e-05, 0.3: 0.0001318, 1.0: 0.001482, 3.0: 0.0127, 10.0: 0.1771}
