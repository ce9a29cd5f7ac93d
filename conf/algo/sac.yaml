# SAC; its baseline for the chosen env comes from conf/hparams/<env>_sac.yaml.
name: sac
