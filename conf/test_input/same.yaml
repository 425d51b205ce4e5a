# test_input=same (the default): the test trajectories' input is the training's family and keys
{}
