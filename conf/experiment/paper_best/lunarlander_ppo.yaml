# @package _global_
# The paper's best PPO LunarLander configuration (protocol.md section 6): from base/dehb,
# multi objective, optimisation run 5; the baseline hyperparameters with searched reward
# weights. o_goal 207 (4%) in the published data. Found with 16 envs: protocol=as_run sets them.
defaults:
  - override /env: lunarlander
  - override /algo: ppo
  - override /protocol: as_run  # the setting the published value came from

env:
  reward:
    weights: {distance: 3.0786, velocity: 0.9890, tilt: 0.2229, legs: 4.5375}
