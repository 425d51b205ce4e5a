# duffing trained on a multisine, tested on a chirp it never saw.
version: 1
doc: >-
  The inputs study's unseen-input protocol: trained on a multisine of amplitude 1, tested under a chirp
  of amplitude 1 (a family of inputs absent from training). The inputs study's runs are reused.
protocol: [+experiment=inputs_unseen, system=duffing, test_input=chirp, test_input.amplitude=1]
seeds: [0, 1, 2, 3, 4]
score_states: [x2]
