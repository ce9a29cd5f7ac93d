# dehb/dehb, the paper's method: hyperparameters and reward weights jointly.
name: combined
hyperparameters: true
reward: search
