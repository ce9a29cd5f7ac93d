# @package _global_
# The paper's best PPO Humanoid configuration (protocol.md section 6): from dehb/dehb, multi
# objective, optimisation run 4. o_goal 6068 in the published data.
defaults:
  - override /env: humanoid
  - override /algo: ppo
  - override /protocol: as_run  # the setting the published value came from
  - override /objective: multi

algo:
  learning_rate: 0.00035969
  one_minus_gamma: 0.03797  # gamma 0.96203
  gae_lambda: 0.96608
  clip_range: 0.15640
  ent_coef: 0.0065775
  vf_coef: 0.35037
  batch_size: 512
env:
  reward:
    weights: {forward: 9.2875, healthy: 2.8268, ctrl: 0.93857}
