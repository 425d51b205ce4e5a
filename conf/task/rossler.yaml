# Rossler, autonomous, measured through x2, without noise (the system's own data defaults).
version: 1
doc: >-
  The Rossler attractor without input, measured through x2 (conf/system/rossler.yaml), no measurement
  noise. The observer must recover x1 and x3; x3 spends most of its time near zero and spikes.
protocol: [system=rossler, noise=0, test_noise=0]
seeds: [0, 1, 2, 3, 4]
score_states: [x1, x3]
