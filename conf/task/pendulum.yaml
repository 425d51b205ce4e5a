# The double pendulum, trained and tested on recordings (pieces 21-26 held out).
version: 1
doc: >-
  The double pendulum study's protocol (conf/experiment/pendulum_data.yaml): trained on recorded pieces,
  tested on pieces 21-26, measured through the first angle. The observer must recover the second angle
  and both angular velocities. The published parameters the filters use were identified on pieces that
  include the test pieces.
protocol: [+experiment=pendulum]
seeds: [0, 1, 2, 3, 4]
score_states: [phi2, dphi1, dphi2]
