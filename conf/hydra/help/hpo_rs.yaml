# `python -m hpo_rs --help`: the groups a user picks (tests/config checks each option exists).
app_name: hpo_rs
header: |
  hpo_rs: one RL training, or (with -m) a DEHB sweep that tunes its hyperparameters and reward
  weights together (Dierkes et al., "Combining Automated Optimisation of Hyperparameters and
  Reward Shape", RLC 2024).
footer: |
  Examples:
    python -m hpo_rs env=lunarlander algo=ppo budget=smoke            # one training
    python -m hpo_rs env=wipe algo=sac objective=multi -m             # the paper's combined sweep
    python -m hpo_rs env=ant algo=sac hydra.sweeper.dry_run=true -m   # its cost, nothing launched
    python -m hpo_rs env=gymnasium env.id=Hopper-v5 algo=sac budget=smoke  # your own env
    python -m hpo_rs env=gymnax env.id=CartPole-v1 algo=ppo budget=smoke 'seed=[1,2,3]'

  Every key can be overridden (key=value); `--cfg job` prints the composed config.
  Campaigns (5 runs x 10 trainings per cell): python -m launchers.campaign --help
template: |
  ${hydra.help.header}
  == Groups (group=option) ==
  env:            lunarlander, ant, humanoid, wipe, gymnasium, brax, gymnax (your own env:
                  env=gymnasium env.id=<id>, env=brax env.name=<name>, env=gymnax env.id=<id>
                  (JAX-native: a job's seeds in one program); docs/your-environment.md)
  algo:           ppo, sac
  search:         combined (hyperparameters and reward weights; the default), hpo, rpo,
                  combined_rs (weights drawn at random), none (a plain training)
  objective:      single, multi (the paper's scalarisation: mean -/+ std of the task objective)
  budget:         paper, small, smoke, demo (the main demo's: 50k PPO steps)
  protocol:       as_printed (the paper's text; the default), as_run (what produced the
                  published data: README, "Protocols")
  scaling:        explicit, implicit (Brax SAC reward scaling)
  logger:         none (the default), tensorboard, wandb (offline W&B runs): in each job dir
  experiment:     paper_best/<env>_<algo>, landscape/<hyperparameter>_<weight>
  hydra/launcher: local (default), slurm, slurm_gpu, basic
  hydra/sweeper:  dehb (default), random

  ${hydra.help.footer}
