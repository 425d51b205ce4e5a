# The leaderboard's search grid of wm (python -m bench.leaderboard): the paper's prior bounds.
gamma: [1, 3, 10, 30, 100, 300, 1000]
