# The leaderboard's search grid of ssm: the modes per layer and the training window, picked by validation.
method.state: [4, 8]
method.window: [64, 256]
