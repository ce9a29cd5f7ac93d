# @package _global_
# Brax PPO on Humanoid as run: 5e7 env steps with 2048 envs (every published base/base and
# optimised row: num_timesteps 50000000, num_envs 2048; the paper's Table 5 repeats SAC's
# values). Ten evaluations at the full budget, as at the paper's budget.
algo:
  training_steps: 50000000
  eval_every_steps: 5000000
  n_envs: 2048
# The paper's wall-clock (36 h x 6 GPUs for 399 trainings) was measured at these 5e7 steps:
# 26,000 steps/s, not the 2,700 that config.yaml derives for the paper's 5.2e6.
job_resources:
  steps_per_s:
    humanoid_ppo: 26000
