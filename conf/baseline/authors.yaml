# Baseline hyperparameters as the authors' code ran them, where it differs from the paper
# (conf/hparams_variant/<env>_<algo>_authors.yaml), e.g. PPO LunarLander with 16 envs.
name: authors
