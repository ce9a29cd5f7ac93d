# @package _global_
# The paper's best SAC Ant configuration (protocol.md section 6): from dehb/rs, single
# objective, optimisation run 1; explicit scaling (these weights already have the default L1
# norm, 2.5). o_goal 8470 in the published data.
defaults:
  - override /env: ant
  - override /algo: sac
  - override /protocol: as_run  # the setting the published value came from

algo:
  learning_rate: 0.00070305
  one_minus_gamma: 0.01703  # gamma 0.98297
  tau: 0.0044479
  batch_size: 512
env:
  reward:
    weights: {forward: 2.2535, healthy: 0.13697, ctrl: 0.10955}
    scale: 7.4478  # alpha
