# SAC baseline on LunarLander (protocol.md section 3).
learning_rate: 3.0e-4
one_minus_gamma: 0.01  # gamma 0.99
tau: 0.01
batch_size: 256
n_envs: 1
train_freq: 1
gradient_steps: 1
learning_starts: 10000
buffer_size: 1000000
net_arch: [400, 300]
training_steps: 500000
eval_every_steps: 25000  # authors' code: every 25k env steps
