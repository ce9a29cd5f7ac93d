# A miniature of the study (`make campaign-smoke`): LunarLander SAC, single objective, the
# baseline and the combined search, 2 optimisation runs x 2 evaluation seeds, smoke budget
# (each sweep one DEHB bracket of 13 trials; about 15 minutes on 2 CPU cores).
name: smoke
environments: [lunarlander]
algorithms: [sac]
objectives: [single]
experiments: [base/base, dehb/dehb]
optimisation_seeds: [1, 2]
evaluation_seeds: [11, 12]
budget: smoke
overrides: []
sweep_overrides: []
training_overrides: []
workers: 0  # evaluation trainings at once; 0: one per core
