# PPO hyperparameter search space (protocol.md section 3; the paper's ranges).
# Hydra sweep grammar; `relative_choice` multiplies the (env, algo) baseline's value.
learning_rate: tag(log, interval(1e-6, 1e-2))
one_minus_gamma: tag(log, interval(0.001, 0.2))  # the paper prints 0.02: a typo (gamma 0.83 occurs)
gae_lambda: interval(0.8, 1.0)
clip_range: interval(0.1, 0.4)
ent_coef: interval(0.0, 0.1)
vf_coef: interval(0.3, 0.7)
batch_size: {relative_choice: [0.5, 1, 2]}  # {b/2, b, 2b}
