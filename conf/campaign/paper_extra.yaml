# Cells beyond the paper: multi-objective random reward search (dehb/rs) on Ant, Humanoid and
# Wipe, which the paper never ran ("-" in its tables); 25 sweeps, under the study's protocol
# so that they sit beside the `paper` preset's cells (same --out: the tables join them).
name: paper_extra
environments: [ant, humanoid, wipe]
algorithms: [ppo, sac]
objectives: [multi]
experiments: [dehb/rs]
optimisation_seeds: [1, 2, 3, 4, 5]
evaluation_seeds: [11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
budget: paper
overrides: [protocol=as_run]
