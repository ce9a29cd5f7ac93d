defaults:
  - override hydra/sweeper: dehb
  - _self_

x: 0.0
y: 0.0
seed: 0
budget: 90
maximize: false
fail_jobs: []
fail_above: null
nan_jobs: []
hang_jobs: []
die_jobs: []  # the job's process kills itself (SIGKILL): a crash, the OOM killer
hang_marker_dir: ${hydra:sweep.dir}
sleep_per_budget: 0.0
sleep_noise: 0.0
reject: null  # anything else fails the task's own check (app.check)
mode: a  # a conditional space's parent: `z` means something only with mode b
z: 0.0

hydra:
  sweeper:
    params:
      x: interval(-5.0, 10.0)
      y: interval(0.0, 15.0)
    fidelity:
      key: budget
      max: 90
    seeds:
      key: seed
      values: [1, 2]
    limits:
      brackets: 3
    n_workers: 2
    poll_interval_s: 0.05
  sweep:
    dir: ${oc.env:SWEEP_DIR}
    subdir: ${hydra.job.num}
  job:
    chdir: false
