# The leaderboard's search grid of gru: the hidden size and the training window, picked by validation.
method.hidden: [[8], [16]]
method.window: [64, 256]
