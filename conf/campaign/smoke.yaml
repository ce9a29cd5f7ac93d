# A miniature of the study (`make campaign-smoke`): LunarLander PPO, single objective, the
# baseline and the combined search, 2 optimisation runs x 2 evaluation seeds, smoke budget
# (90k steps; each sweep one DEHB bracket of 13 trials). PPO rather than SAC: SBX SAC is
# update-bound on a CPU (one smoke sweep 8.5 min, the whole campaign about 25 min on 2 cores).
name: smoke
environments: [lunarlander]
algorithms: [ppo]
objectives: [single]
experiments: [base/base, dehb/dehb]
optimisation_seeds: [1, 2]
evaluation_seeds: [11, 12]
budget: smoke
overrides: []
sweep_overrides: []
training_overrides: []
workers: 0  # evaluation trainings at once; 0: one per core
