"""hpo-rs: combined optimisation of RL hyperparameters and reward shape."""
