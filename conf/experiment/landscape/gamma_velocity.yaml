# @package _global_
# The gamma x velocity-weight landscape of LunarLander PPO (grid, seeds, table:
# conf/landscape/default.yaml): Hydra's basic sweeper over every point and seed.
defaults:
  - /landscape: default
  - override /env: lunarlander
  - override /algo: ppo
  - override /protocol: as_run  # the published grids were trained so (16 envs)
  - override /sweeper_inputs: none
  - override /hydra/sweeper: basic
  - override /hydra/callbacks: landscape

landscape:
  hyperparameter: gamma
  weight: velocity
reuse_records: true  # rerun the same command to resume: finished points are not retrained
hydra:
  sweep:  # fixed, so a rerun finds its records
    dir: multirun/landscape/${landscape.hyperparameter}_${landscape.weight}
  sweeper:
    params:
      algo.one_minus_gamma: ${hpo_rs.landscape_axis:gamma}
      env.reward.weights.velocity: ${hpo_rs.landscape_axis:velocity}
      seed: ${hpo_rs.landscape_axis:seeds}
    max_batch_size: ${landscape.batch_size}
