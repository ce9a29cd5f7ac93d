# Brax PPO baseline on Humanoid (protocol.md section 3; the paper's values).
learning_rate: 3.0e-4
one_minus_gamma: 0.03  # gamma 0.97
gae_lambda: 0.95
clip_range: 0.3
ent_coef: 0.001
vf_coef: 0.5
batch_size: 1024
n_minibatches: 32
n_steps: 10
n_epochs: 8
n_envs: 64
max_grad_norm: null  # Brax's default: no gradient clipping
normalize_observations: true
net_arch: [32, 32, 32, 32]  # Brax's PPO default policy network (value: 256 x 5)
training_steps: 5242880  # the authors' code: 5e7 (protocol=as_run)
eval_every_steps: 524288
