# SAC baseline on Wipe (protocol.md section 3).
learning_rate: 3.0e-4
one_minus_gamma: 0.01  # gamma 0.99
tau: 0.005
batch_size: 256
n_envs: 5
vec_env: subproc  # one process per env: robosuite's step is the bottleneck
train_freq: 1
gradient_steps: 2
learning_starts: 100
buffer_size: 1000000
net_arch: [256, 256]
training_steps: 1250000
eval_every_steps: 125000  # authors' code: every 125k env steps, 20 episodes (budget)
