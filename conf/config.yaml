# Primary config: one training job. `python -m hpo_rs env=lunarlander algo=sac`.
defaults:
  - _self_
  - env: lunarlander
  - algo: sac
  # as_printed (the paper's text; the default) or as_run (what produced the published data):
  # conf/protocol/, with the per-pair differences applied below. README, "Protocols".
  - protocol: as_printed
  # SAC on Brax: explicit (default, the paper's main results) or implicit reward scaling,
  # conf/reward_scaling/<env>_<algo>_<scaling>.yaml; other (env, algo) pairs have none.
  - scaling: explicit
  - optional reward_scaling@env.reward: ${env}_${algo}_${scaling}
  # ... and where the protocol changes it (as_run inverts Humanoid's normalisation).
  - optional protocol_scaling@env.reward: ${env}_${algo}_${scaling}_${protocol}
  # The baseline hyperparameters of the chosen (env, algo): conf/hparams/<env>_<algo>.yaml
  # (protocol.md section 3, the paper's values); an env without one trains with the library
  # defaults in conf/algo/<algo>.yaml (env=brax: conf/hparams/brax_<algo>.yaml).
  - optional hparams@algo: ${env}_${algo}
  - objective: single
  - budget: paper
  # What a sweep spends at that budget: seeds per configuration, DEHB brackets per algorithm
  # (conf/sweep_budget/<budget>.yaml; the sweeper's inputs read it, a training ignores it).
  - optional sweep_budget: ${budget}
  # A sweep (-m) searches what `search` names; the paper's method by default. A single
  # training ignores it (the sweeper passes the searched values as overrides).
  - search: combined
  - search_space/hpo@search_space.hpo: ${algo}
  - evaluation: default
  - logger: none  # tensorboard: event files in each job dir (conf/logger/)
  # The sweeper and what it needs from the task: DEHB (conf/sweeper_inputs/hpo_rs.yaml; also
  # hydra/sweeper=random); `sweeper_inputs=none` leaves Hydra's basic sweeper, with no inputs.
  - sweeper_inputs: hpo_rs
  # Where the protocol differs for this (env, algo): baseline, search space, reward ranges,
  # conf/protocol_variant/<env>_<algo>_<protocol>.yaml (absent where nothing differs).
  - optional protocol_variant: ${env}_${algo}_${protocol}
  # ... and where it differs for one search of one pair (conf/protocol_search/).
  - optional protocol_search: ${env}_${algo}_${search}_${protocol}
  - experiment: null
  - optional local: default
  - override hydra/launcher: local
  - override hydra/help: hpo_rs

seed: 0  # training seed; evaluation reset seeds are derived from it
budget_steps: null  # training env steps of this run (the sweeper's fidelity); null: the budget's max
compilation_cache_dir: .cache/jax  # JAX's persistent compilation cache, shared by all jobs; null: off
# XLA:CPU's instruction-set cap (--xla_cpu_max_isa; a user's own XLA_FLAGS setting wins); null:
# XLA's default. AVX2: an AVX-512 target records LLVM's tuning flags, which the cache loader
# then reports as missing CPU features on the machine that compiled them (README, "Config").
xla_cpu_max_isa: AVX2
# A job whose output folder already holds a finished record of exactly this resolved config
# returns it instead of training again (landscapes: rerun the same command to resume).
reuse_records: false
# Every training writes its selected policy beside its record (policy.zip, the SB3 model file
# SBX loads: about 0.6 MB for PPO's 64x64 networks, 1.5 MB for SAC's 256x256, more for larger
# nets); `python -m hpo_rs play <job dir>` renders it. false: no policy files (large sweeps).
save_policy: true

# What one training job asks a cluster for (hydra/launcher=slurm and slurm_gpu read it).
# Time limit = start-up and compilation + safety_factor x (its steps / steps_per_s), for the
# job's longest training (the sweep's full budget; all seeds where seeds.mode=all). Keys:
# `<env>_<algo>`, `<env>`, `<algo>`, `default`. steps_per_s is what the paper's wall-clock
# implies per training (protocol.md section 4: run hours x workers / (full-budget equivalents
# x 3 seeds); LunarLander on 1 CPU core, Brax on 1 V100); Wipe from our own 2-core runs.
job_resources:
  startup_min: 10
  safety_factor: 2.0
  steps_per_s:
    lunarlander_ppo: 1100  # 4 h x 25 cores / 399 trainings of 1e6 steps
    lunarlander_sac: 22  # 60 h x 25 cores / 240 trainings of 5e5
    ant_ppo: 8000  # 12 h x 6 GPUs / 399 trainings of 5.2e6 (as run, 5e7: protocol_variant)
    ant_sac: 3900  # 15 h x 6 GPUs / 240
    humanoid_ppo: 2700  # 36 h x 6 GPUs / 399
    humanoid_sac: 970  # 60 h x 6 GPUs / 240
    wipe_sac: 30  # measured here: 5 subprocess envs, SBX SAC, 2 gradient steps per step
    # any other env (env=gymnasium, env=brax, your own): conservative per-algorithm rates,
    # SBX on one CPU core (MuJoCo PPO ~1,000 steps/s, SAC update-bound ~50); override
    # job_resources.steps_per_s.<env>_<algo> for yours
    ppo: 1000
    sac: 50
  cpus: {default: 1, wipe: 6, ant: 8, humanoid: 8}  # Wipe: 5 env processes + the learner

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${env.name}_${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${env.name}_${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
