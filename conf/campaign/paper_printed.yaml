# The paper's cells (as the `paper` preset) under the paper's text (protocol=as_printed: its
# baselines, search spaces and rules; README "Protocols"). Its numbers are not the published
# ones: compare them with `paper`'s.
name: paper_printed
environments: [lunarlander, ant, humanoid, wipe]
algorithms: [ppo, sac]
objectives: [single, multi]
experiments: [base/base, base/dehb, dehb/base, dehb/rs, dehb/dehb]
exclude: ["*/multi/base/base", "ant/*/multi/dehb/rs*", "humanoid/*/multi/dehb/rs*", "wipe/*/multi/dehb/rs*"]
optimisation_seeds: [1, 2, 3, 4, 5]
evaluation_seeds: [11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
budget: paper
overrides: [protocol=as_printed]
