# The paper's budget: the baselines' full training steps, 128 evaluation episodes (Wipe: 20
# during training). Its sweep's seeds and brackets: conf/sweep_budget/paper.yaml.
name: paper
step_scale: {default: 1.0}
eval_episodes: {default: 128, wipe: 20}  # periodic (authors' code: 20 for Wipe)
final_eval_episodes: 128
