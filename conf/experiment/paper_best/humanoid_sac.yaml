# @package _global_
# The paper's best SAC Humanoid configuration (protocol.md section 6): from dehb/rs, single
# objective, optimisation run 2. The weights as sampled and trained: the study's code did not
# rescale Humanoid's weights under explicit scaling (protocol=as_run keeps them). o_goal 6584.
defaults:
  - override /env: humanoid
  - override /algo: sac
  - override /protocol: as_run  # the setting the published value came from

algo:
  learning_rate: 0.00078057
  one_minus_gamma: 0.03139  # gamma 0.96861
  tau: 0.029768
  batch_size: 1024
env:
  reward:
    weights: {forward: 7.6195, healthy: 2.9901, ctrl: 0.91656}
    scale: 7.4024  # alpha
