# The paper's sweep at `budget=paper`: every configuration trains on three seeds, DEHB runs
# 50 brackets for PPO and 30 for SAC (133 and 80 full-budget equivalents).
seeds: [5, 6, 7]  # training seeds per configuration
brackets: {ppo: 50, sac: 30}  # DEHB brackets per algorithm
