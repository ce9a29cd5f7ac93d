# @package _global_
# Brax SAC on Ant as run: the learning rate searched up to 1e-3 (config_brax_ant/search_space/
# sac_*.yaml), and the replay buffer of the published rows, 1038576 (a typo of 2^20 =
# 1048576 in the authors' config, kept: this protocol reproduces what ran).
algo:
  buffer_size: 1038576
search_space:
  hpo:
    learning_rate: tag(log, interval(1e-6, 1e-3))
