# @package _global_
# Brax PPO on Ant as run: 5e7 env steps with 4096 envs (every published base/base and
# optimised row: num_timesteps 50000000, num_envs 4096; the paper's Table 5 repeats SAC's
# values). Ten evaluations at the full budget, as at the paper's budget.
algo:
  training_steps: 50000000
  eval_every_steps: 5000000
  n_envs: 4096
# The paper's wall-clock (12 h x 6 GPUs for 399 trainings) was measured at these 5e7 steps:
# 77,000 steps/s, not the 8,000 that config.yaml derives for the paper's 5.2e6.
job_resources:
  steps_per_s:
    ant_ppo: 77000
