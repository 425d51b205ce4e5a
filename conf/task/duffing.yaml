# duffing, autonomous, measured through x1, without noise (the system's own data defaults).
version: 1
doc: >-
  The duffing oscillator without input, measured through x1 (conf/system/duffing.yaml: its training trajectory,
  filter and test trajectories), no measurement noise. The observer must recover x2.
protocol: [system=duffing, noise=0, test_noise=0]
seeds: [0, 1, 2, 3, 4]
score_states: [x2]
