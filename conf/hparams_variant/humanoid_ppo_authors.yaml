# The authors' code trained Brax PPO on humanoid for 5e7 steps with 2048 envs.
training_steps: 50000000
eval_every_steps: 5000000
n_envs: 2048
