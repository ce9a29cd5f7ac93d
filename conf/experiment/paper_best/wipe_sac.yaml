# @package _global_
# The paper's best SAC Wipe configuration (protocol.md section 6): from dehb/dehb, single
# objective, optimisation run 5. o_goal 137 (5%) in the published data.
defaults:
  - override /env: wipe
  - override /algo: sac
  - override /protocol: as_run  # the setting the published value came from

algo:
  learning_rate: 0.00031010
  one_minus_gamma: 0.16982  # gamma 0.83018
  tau: 0.0060132
  batch_size: 256
env:
  reward:
    weights:
      unit_wiped_reward: 82.396
      distance_multiplier: 7.7454
      distance_th_multiplier: 2.6028
      wipe_contact_reward: 0.59423
      excess_force_penalty_mul: 0.030870
      ee_accel_penalty: 0.88861
      arm_limit_collision_penalty: -83.086
