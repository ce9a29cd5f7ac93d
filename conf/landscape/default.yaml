# A reward-landscape grid (protocol.md section 4; `experiment=landscape/<hp>_<weight>`): one
# hyperparameter against one reward weight of LunarLander PPO, everything else at baseline,
# `seeds` trainings per point at the chosen budget. 100 x 100 x 10 = 100,000 trainings at the
# paper's size: set `landscape.points` (e.g. 10) for a first look, and run it on SLURM
# (`hydra/launcher=slurm landscape.batch_size=1000`: arrays of 1,000 jobs).
points: 100  # per axis
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
batch_size: ${hpo_rs.cpu_count:}  # jobs per launch (the local launcher runs a batch at once)
hyperparameter: ???  # a key of `landscape.axes`
weight: ???  # a key of `landscape.axes` (a reward weight of the env)
# Each axis: its range and grid (linear or geometric). gamma is searched as 1 - gamma
# (`algo.one_minus_gamma`), so its table column holds 1 - gamma, as the published tables do.
axes:
  gamma: {low: 1.0e-4, high: 0.2, spacing: geometric}
  gae_lambda: {low: 0.8, high: 1.0, spacing: linear}
  learning_rate: {low: 1.0e-5, high: 1.0e-2, spacing: geometric}
  distance: {low: 0.0, high: 10.0, spacing: linear}
  velocity: {low: 0.0, high: 10.0, spacing: linear}
  tilt: {low: 0.0, high: 10.0, spacing: linear}
# The table `analysis` plots (`make figures RESULTS=outputs/campaign` draws it beside the
# campaign's figures); one row per grid point, the per-seed o_goal means as a list.
table: outputs/campaign/landscapes/${landscape.hyperparameter}_${landscape.weight}.csv
