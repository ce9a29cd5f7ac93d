# dehb/rs (ablation): DEHB searches the hyperparameters; reward weights are drawn uniformly in
# their ranges, seeded by the configuration's hyperparameters and the sweep seed.
name: combined_rs
hyperparameters: true
reward: random
# Brax SAC's alpha (env.reward.scale): drawn with the weights, or searched by DEHB with the
# hyperparameters (the study's code); set by the protocol.
alpha: ${protocol.alpha}
