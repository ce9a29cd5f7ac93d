# The paper's budget: the baselines' full training steps, 128 evaluation episodes (Wipe: 20
# during training).
name: paper
step_scale: {default: 1.0}
eval_episodes: {default: 128, wipe: 20}  # periodic (authors' code: 20 for Wipe)
final_eval_episodes: 128
seeds: [5, 6, 7]  # training seeds per configuration in a sweep
brackets: {ppo: 50, sac: 30}  # DEHB brackets: 133 and 80 full-budget equivalents
