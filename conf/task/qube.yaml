# The Quanser Qube, trained and tested on recordings of the device.
version: 1
doc: >-
  The Qube study's protocol (conf/experiment/qube_data.yaml): trained on the training recordings of the
  rotary pendulum, tested on its test recordings, measured through the motor angle theta. The observer
  must recover the pendulum angle and both velocities. The filters use the published model. The Qube
  study's runs are reused.
protocol: [+experiment=qube, data.train_on=recordings]
seeds: [0, 1, 2, 3, 4]
score_states: [alpha, theta_dot, alpha_dot]
