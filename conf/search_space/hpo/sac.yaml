# SAC hyperparameter search space (protocol.md section 3; the paper's ranges).
learning_rate: tag(log, interval(1e-6, 1e-2))  # authors' code: upper bound 1e-3
one_minus_gamma: tag(log, interval(0.001, 0.2))
tau: tag(log, interval(0.001, 0.1))
batch_size: {relative_choice: [0.5, 1, 2]}  # {b/2, b, 2b}
