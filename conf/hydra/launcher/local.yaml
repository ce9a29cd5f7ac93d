# The local default: submitit's local executor, so the sweeper keeps several trainings in
# flight (hydra.sweeper.n_workers, default: every core) and tells each result as it arrives.
# Never SLURM by accident: the executor kind is fixed here, not guessed from `sbatch`.
defaults:
  - submitit_local

submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 1440
cpus_per_task: 1
tasks_per_node: 1
nodes: 1
