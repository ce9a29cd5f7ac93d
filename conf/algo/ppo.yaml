# PPO; its baseline for the chosen env comes from conf/hparams/<env>_ppo.yaml.
name: ppo
