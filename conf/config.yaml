# Primary config: one training job. `python -m hpo_rs env=lunarlander algo=sac`.
defaults:
  - _self_
  - env: lunarlander
  - algo: sac
  - baseline: paper
  # Where the authors' code searched other reward ranges: conf/env_variant/<env>_<baseline>.yaml.
  - optional env_variant@env: ${env}_${baseline}
  # SAC on Brax: explicit (default, the paper's main results) or implicit reward scaling,
  # conf/reward_scaling/<env>_<algo>_<scaling>.yaml; other (env, algo) pairs have none.
  - scaling: explicit
  - optional reward_scaling@env.reward: ${env}_${algo}_${scaling}
  # The baseline hyperparameters of the chosen (env, algo): conf/hparams/<env>_<algo>.yaml
  # (protocol.md section 3, the paper's values) ...
  - hparams@algo: ${env}_${algo}
  # ... and, with baseline=authors, where the authors' code differs from the paper:
  # conf/hparams_variant/<env>_<algo>_authors.yaml (absent where the two agree).
  - optional hparams_variant@algo: ${env}_${algo}_${baseline}
  - objective: single
  - budget: paper
  - search: none
  - search_space/hpo@search_space.hpo: ${algo}
  - evaluation: default
  - experiment: null
  - optional local: default
  - override hydra/launcher: local
  - override hydra/sweeper: dehb

seed: 0  # training seed; evaluation reset seeds are derived from it
budget_steps: null  # training env steps of this run (the sweeper's fidelity); null: the budget's max
compilation_cache_dir: .cache/jax  # JAX's persistent compilation cache, shared by all jobs; null: off

hydra:
  sweeper:
    # The sweeper knows no RL: everything it needs is derived here from the groups above.
    params: ${hpo_rs.search_params:}
    random_weights: ${hpo_rs.random_weights:}
    direction: ${env.task_objective.direction}
    fidelity:
      key: budget_steps
      max: ${hpo_rs.max_steps:}
      quantum: ${hpo_rs.rollout_quantum:}
    seeds:
      key: seed
      values: ${budget.seeds}
    limits:
      brackets: ${budget.brackets.${algo.name}}
  job:
    chdir: false
  run:
    dir: outputs/${env.name}_${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${env.name}_${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
