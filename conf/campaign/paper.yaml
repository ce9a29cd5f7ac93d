# The study as it ran (protocol.md section 4; protocol=as_run, README "Protocols"): exactly the
# cells the paper reports, 5 optimisation runs (seeds 1..5) per optimised cell, each run's
# incumbent retrained on evaluation seeds 11..20 at the full budget, and one baseline per
# env x algo on the same 10 seeds (the paper prints it across both objective columns; the
# published baseline rows are identical in both). Its tables compare with the published ones.
# Paper wall-clock per optimisation run: LunarLander PPO 4 h, SAC 60 h (~25 cores); Ant 12 h /
# 15 h, Humanoid 36 h / 60 h (~6 V100s); Wipe SAC 120 h (~32 cores). Run it on a cluster: see
# README, "The campaign". The paper's text instead: paper_printed; cells it never ran:
# paper_extra.
name: paper
environments: [lunarlander, ant, humanoid, wipe]
algorithms: [ppo, sac]
objectives: [single, multi]
experiments: [base/base, base/dehb, dehb/base, dehb/rs, dehb/dehb]
# the paper has no multi-objective random search beside LunarLander ("-" in its tables), and
# one baseline per env x algo (trained with the single objective's checkpoint selection)
exclude: ["*/multi/base/base", "ant/*/multi/dehb/rs*", "humanoid/*/multi/dehb/rs*", "wipe/*/multi/dehb/rs*"]
optimisation_seeds: [1, 2, 3, 4, 5]
evaluation_seeds: [11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
budget: paper
overrides: [protocol=as_run]
sweep_overrides: []
training_overrides: []
workers: 0
