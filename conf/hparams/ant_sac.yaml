# Brax SAC baseline on Ant (protocol.md section 3). alpha (5) is the reward scale, in
# conf/reward_scaling/ant_sac_explicit.yaml.
learning_rate: 3.0e-4
one_minus_gamma: 0.05  # gamma 0.95
tau: 0.005
batch_size: 512
n_envs: 256
train_freq: 1
gradient_steps: 64
learning_starts: 8192  # min replay size
buffer_size: 1048576  # 2^20
normalize_observations: true
net_arch: [256, 256]
training_steps: 5242880
eval_every_steps: 524288
