# The leaderboard's search grid of kkl_learned: the filter's learning rate (0 keeps the task's filter), picked by validation.
method.lr_filter: [0.0, 1e-3, 1e-2]
