# TensorBoard event files in each job's output dir (`<job dir>/tensorboard/`): the periodic
# evaluations (eval/*), SB3's training losses and episode returns (train/*, rollout/*) or
# Brax's training metrics (training/*), against env steps. `tensorboard --logdir multirun/`.
name: tensorboard
