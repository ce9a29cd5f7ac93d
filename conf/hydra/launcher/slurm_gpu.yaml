# SLURM with one GPU per job, for Brax (JAX on CUDA: `make install EXTRAS=brax,robosuite,dev,cuda`).
# Partition, account and the like are cluster facts: conf/local/slurm_gpu.yaml (git-ignored;
# see conf/local/example.yaml.txt), e.g. `partition: gpu`.
# `hydra/launcher=slurm_gpu` also needs `hydra.sweeper.n_workers`: jobs in flight at once.
defaults:
  - submitit_slurm
  - _self_
  # this cluster's facts (partition, account, qos, ...): conf/local/slurm_gpu.yaml, git-ignored
  - optional /local@_here_: slurm_gpu

submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: ${hpo_rs.job_minutes:}  # start-up, compilation and training at the budget
gpus_per_node: 1
tasks_per_node: 1
nodes: 1
cpus_per_task: ${hpo_rs.job_cpus:}  # host work: compilation, evaluation bookkeeping
mem_gb: 32
setup:
  # JAX must not grab 75% of GPU memory in each of the jobs sharing a node.
  - export XLA_PYTHON_CLIENT_PREALLOCATE=false
