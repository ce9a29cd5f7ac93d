# Brax SAC for any Brax env (env=brax env.name=...): the paper's Brax SAC baseline, which
# follows Brax's own published Ant settings (conf/hparams/ant_sac.yaml), with reward scale 1
# (alpha has no preset outside Ant and Humanoid). Override any key.
defaults:
  - ant_sac
