# The double pendulum, trained on its published model, tested on recordings.
version: 1
doc: >-
  Sim-to-real: trained on trajectories of the double pendulum's published model (data.train_on=model),
  tested on the recorded pieces 21-26.
protocol: [+experiment=pendulum, data.train_on=model]
seeds: [0, 1, 2, 3, 4]
score_states: [phi2, dphi1, dphi2]
