# The leaderboard's search grid of pf: the process noise q, the particle count and the floor of R,
# picked by validation as the other filters' q is (a floor keeps few particles from collapsing).
method.q: [1.0e-05, 1.0e-03, 0.01]
method.particles: [200, 1000]
method.r_floor: [1.0e-06, 0.01]
