# The leaderboard's search grid of ekf: the process noise q and the floor of R, picked by validation
# (a run with method.q=null reads the tuned table instead; the leaderboard searches as for every design).
method.q: [1.0e-08, 1.0e-05, 0.01]
method.r_floor: [1.0e-06, 0.01]
