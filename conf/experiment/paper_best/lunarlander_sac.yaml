# @package _global_
# The paper's best SAC LunarLander configuration (protocol.md section 6): from dehb/dehb,
# single objective, optimisation run 1. o_goal 161 (6.6%) in the published data.
defaults:
  - override /env: lunarlander
  - override /algo: sac
  - override /protocol: as_run  # the setting the published value came from

algo:
  learning_rate: 0.00099838
  one_minus_gamma: 0.01138  # gamma 0.98862
  tau: 0.077154
  batch_size: 256
env:
  reward:
    weights: {distance: 5.9019, velocity: 2.6915, tilt: 1.1028, legs: 5.4652}
