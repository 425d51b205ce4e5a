# The leaderboard's search grid of pon: the regularizer's weight lambda around the suite's default 1e-3.
method.weight: [0.0001, 0.001, 0.01]
