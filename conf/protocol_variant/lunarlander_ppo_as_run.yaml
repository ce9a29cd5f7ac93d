# @package _global_
# PPO on LunarLander as the authors' code ran it: 16 envs (the landscapes too) and batch
# choices {512, 1024, 2048} (config_gym_lunar/search_space/ppo_*.yaml; 22 of the 30 published
# incumbents have 512). The baseline's batch stays 64, as in the published base/base rows.
algo:
  n_envs: 16
search_space:
  hpo:
    batch_size: choice(512, 1024, 2048)
