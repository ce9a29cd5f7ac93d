# The sweep at `budget=small` (a tenth of the paper's steps).
seeds: [5, 6, 7]
brackets: {ppo: 8, sac: 5}
