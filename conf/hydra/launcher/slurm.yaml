# SLURM on CPU nodes (LunarLander, Wipe): each training one job, its time limit and CPUs sized
# from `job_resources` (conf/config.yaml) for the chosen env, algo and budget. Partition,
# account and the like are cluster facts: conf/local/slurm.yaml (git-ignored; see
# conf/local/example.yaml.txt). `hydra.sweeper.n_workers` = jobs in flight at once.
defaults:
  - submitit_slurm
  - _self_
  # this cluster's facts (partition, account, qos, ...): conf/local/slurm.yaml, git-ignored
  - optional /local@_here_: slurm

submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: ${hpo_rs.job_minutes:}
cpus_per_task: ${hpo_rs.job_cpus:}
tasks_per_node: 1
nodes: 1
mem_gb: 8
