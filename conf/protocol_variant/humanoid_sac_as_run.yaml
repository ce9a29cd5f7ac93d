# @package _global_
# Brax SAC on Humanoid as run: the learning rate searched up to 1e-3
# (config_brax_humanoid/search_space/sac_*.yaml). Its reward normalisation is inverted:
# conf/protocol_scaling/humanoid_sac_<scaling>_as_run.yaml.
search_space:
  hpo:
    learning_rate: tag(log, interval(1e-6, 1e-3))
