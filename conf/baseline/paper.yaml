# Baseline hyperparameters as the paper's tables print them (the default).
name: paper
