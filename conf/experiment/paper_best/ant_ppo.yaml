# @package _global_
# The paper's best PPO Ant configuration (protocol.md section 6): from dehb/base, single
# objective, optimisation run 3; reward at the defaults. o_goal 8214 in the published data.
defaults:
  - override /env: ant
  - override /algo: ppo
  - override /protocol: as_run  # the setting the published value came from

algo:
  learning_rate: 0.0011224
  one_minus_gamma: 0.03579  # gamma 0.96421
  gae_lambda: 0.83785
  clip_range: 0.27679
  ent_coef: 0.034521  # the paper's table prints 0.345; the published data say 0.034521
  vf_coef: 0.46983
  batch_size: 1024
