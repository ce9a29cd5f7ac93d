# @package _global_
# The inputs of hpo-rs's sweepers (hydra/sweeper=dehb and random, the default). Another
# sweeper (Hydra's basic one: landscapes, evaluation arrays) takes `sweeper_inputs=none`.
# The sweeper knows no RL: everything it needs is derived here from the task's groups.
defaults:
  - override /hydra/sweeper: dehb

hydra:
  sweeper:
    params: ${hpo_rs.search_params:}
    random_weights: ${hpo_rs.random_weights:}
    direction: ${env.task_objective.direction}
    incumbent: ${protocol.incumbent}  # full_budget | any_fidelity (the study's rule)
    validate_task: hpo_rs.run:check_config  # the first trial's config must build, before any job
    pack:  # hydra.sweeper.pack.size=<k>: k trials a job (rejax: one vmapped program); 1: off
      size: 1
      function: hpo_rs.run:run_pack
      static: ${hpo_rs.pack_static:}  # searched hyperparameters that change a program's shapes
    fidelity:
      key: budget_steps
      max: ${hpo_rs.max_steps:}
      quantum: ${hpo_rs.rollout_quantum:}
    seeds:
      key: seed
      values: ${hpo_rs.sweep_seeds:}  # conf/sweep_budget/<budget>.yaml
    limits:
      brackets: ${hpo_rs.sweep_brackets:}
