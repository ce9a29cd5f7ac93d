# Primary config: one training job. `python -m hpo_rs env=lunarlander algo=sac`.
defaults:
  - _self_
  - env: lunarlander
  - algo: sac
  - baseline: paper
  # The baseline hyperparameters of the chosen (env, algo): conf/hparams/<env>_<algo>.yaml
  # (protocol.md section 3, the paper's values) ...
  - hparams@algo: ${env}_${algo}
  # ... and, with baseline=authors, where the authors' code differs from the paper:
  # conf/hparams_variant/<env>_<algo>_authors.yaml (absent where the two agree).
  - optional hparams_variant@algo: ${env}_${algo}_${baseline}
  - objective: single
  - budget: paper
  - search: none
  - evaluation: default
  - experiment: null
  - optional local: default
  - override hydra/launcher: local

seed: 0  # training seed; evaluation reset seeds are derived from it
budget_steps: null  # training env steps of this run (the sweeper's fidelity); null: the budget's max

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${env.name}_${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${env.name}_${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
