# PPO baseline on LunarLander (protocol.md section 3, the paper's table).
learning_rate: 3.0e-4
one_minus_gamma: 0.001  # gamma 0.999
gae_lambda: 0.98
clip_range: 0.2
ent_coef: 0.01
vf_coef: 0.5
batch_size: 64
n_steps: 1024
n_epochs: 4
n_envs: 1  # the paper's table; the authors' code used 16 (protocol=as_run)
net_arch: [64, 64]
training_steps: 1000000
eval_every_steps: 80000  # authors' code: every 80k env steps
