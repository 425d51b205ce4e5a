# The Quanser Qube, trained on its identified model, tested on recordings of the device.
version: 1
doc: >-
  Sim-to-real: trained on trajectories of the identified Qube model (data.train_on=model), tested on the
  device's test recordings. The gap between the model and the device is part of the test.
protocol: [+experiment=qube, data.train_on=model]
seeds: [0, 1, 2, 3, 4]
score_states: [alpha, theta_dot, alpha_dot]
