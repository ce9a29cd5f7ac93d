# The sweep of `make demo` (`budget=demo`): one seed; three PPO brackets, one full Hyperband
# cycle of 8 full budgets.
seeds: [5]
brackets: {ppo: 3, sac: 1}
