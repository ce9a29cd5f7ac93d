# dehb/base: the algorithm's hyperparameters; reward weights at their defaults.
name: hpo
hyperparameters: true
reward: fixed
