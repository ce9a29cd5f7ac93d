# base/dehb: the reward weights (env.reward.ranges); hyperparameters at the baseline.
name: rpo
hyperparameters: false
reward: search
