# The main demo's budget (`make demo`: MountainCar-v0 with PPO, launchers/demo.py): 50,000
# steps at the full rung (SB3's 1e6 x 0.05; rungs 6,144 / 16,384 / 50,000 in whole rollouts),
# an evaluation every 5,000 steps (its sweep: conf/sweep_budget/demo.yaml). About 4 minutes of
# sweep on 2 cores; the baseline trains once more at the full budget.
name: demo
step_scale: {default: 0.05}
eval_episodes: 8
final_eval_episodes: 16
