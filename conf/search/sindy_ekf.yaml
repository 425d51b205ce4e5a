# The leaderboard's search grid of sindy_ekf: the process noise q and the floor of R, picked by validation
# (the model identified once per data set; the grid of the filters with the true model).
method.q: [1.0e-08, 1.0e-05, 0.01]
method.r_floor: [1.0e-06, 0.01]
