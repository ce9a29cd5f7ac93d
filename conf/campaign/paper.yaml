# The whole study (protocol.md section 4): every environment x algorithm pair the study ran,
# both objectives, all five experiments, 5 optimisation runs (seeds 1..5) per optimised cell,
# each run's incumbent retrained on evaluation seeds 11..20 at the full budget, and the
# baseline trained on the same 10 seeds. Paper wall-clock per optimisation run: LunarLander
# PPO 4 h, SAC 60 h (~25 cores); Ant 12 h / 15 h, Humanoid 36 h / 60 h (~6 V100s); Wipe SAC
# 120 h (~32 cores). Run it on a cluster: see README, "The campaign".
name: paper
environments: [lunarlander, ant, humanoid, wipe]
algorithms: [ppo, sac]
objectives: [single, multi]
experiments: [base/base, base/dehb, dehb/base, dehb/rs, dehb/dehb]
optimisation_seeds: [1, 2, 3, 4, 5]
evaluation_seeds: [11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
budget: paper
overrides: []
sweep_overrides: []
training_overrides: []
workers: 0
