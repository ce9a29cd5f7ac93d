# Brax PPO for any Brax env (env=brax env.name=...): the paper's Brax PPO baseline, which
# follows Brax's own published Ant settings (conf/hparams/ant_ppo.yaml). Override any key.
defaults:
  - ant_ppo
