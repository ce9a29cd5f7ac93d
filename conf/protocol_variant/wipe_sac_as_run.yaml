# @package _global_
# SAC on Wipe as run (config_robosuite_wipe/search_space/sac_*.yaml): the learning rate up to
# 1e-3, batch choices {64, 128, 256, 512}, and unit_wiped_reward in [20, 100], where
# robosuite's constraint (completion bonus > distance_multiplier) always holds.
env:
  reward:
    ranges:
      unit_wiped_reward: [20.0, 100.0]
search_space:
  hpo:
    learning_rate: tag(log, interval(1e-6, 1e-3))
    batch_size: choice(64, 128, 256, 512)
