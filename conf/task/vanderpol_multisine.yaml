# vanderpol driven by a multisine input (amplitude 1), the inputs study's protocol.
version: 1
doc: >-
  The inputs study's protocol (conf/experiment/inputs_data.yaml: 100 time units of training, 1000
  samples, 3 test trajectories of 60, validation on held-out time blocks) for vanderpol driven by a random
  multisine of amplitude 1, in training and in test. The inputs study's runs are reused.
protocol: [+experiment=inputs, system=vanderpol, input=multisine, input.amplitude=1]
seeds: [0, 1, 2, 3, 4]
score_states: [x2]
