# dehb/rs (ablation): DEHB searches the hyperparameters; reward weights are drawn uniformly in
# their ranges, seeded by the configuration's hyperparameters and the sweep seed.
name: combined_rs
hyperparameters: true
reward: random
