# The leaderboard's search grid of sn: the prior bounds of the paper's wm grid.
gamma: [1, 3, 10, 30, 100, 300, 1000]
