# @package _global_
# SAC on LunarLander as run: the learning rate searched up to 1e-3, not 1e-2
# (config_gym_lunar/search_space/sac_*.yaml; every published incumbent is below it).
search_space:
  hpo:
    learning_rate: tag(log, interval(1e-6, 1e-3))
