# The paper's budget: the baselines' full training steps, 128 evaluation episodes.
name: paper
step_scale: {default: 1.0}
eval_episodes: 128
final_eval_episodes: 128
