# Brax SAC baseline on Humanoid (protocol.md section 3).
learning_rate: 3.0e-4
one_minus_gamma: 0.01  # gamma 0.99
tau: 0.005
batch_size: 1024
n_envs: 64
train_freq: 1
gradient_steps: 8
learning_starts: 8192
buffer_size: 1048576
normalize_observations: true
net_arch: [256, 256, 128, 64]
training_steps: 5242880
eval_every_steps: 524288
