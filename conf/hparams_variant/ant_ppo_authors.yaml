# The authors' code trained Brax PPO on ant for 5e7 steps with 4096 envs.
training_steps: 50000000
eval_every_steps: 5000000
n_envs: 4096
