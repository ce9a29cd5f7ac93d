# Minutes on a laptop. Every step count of the baseline (training steps, learning starts,
# evaluation interval) scales by the most specific of `<env>_<algo>`, `<algo>`, `default`.
# Measured on a 2-core CPU: SBX PPO ~2,200 env steps/s, SBX SAC 80-120 (update-bound).
name: smoke
step_scale:
  ppo: 0.09  # LunarLander: 1e6 -> 90k steps, eval every 7.2k
  sac: 0.012  # LunarLander: 5e5 -> 6k steps (rungs 667/2k/6k), learning starts 120, eval every 300
eval_episodes: 8
final_eval_episodes: 16
seeds: [5]  # one seed and one bracket: the demo sweep finishes in minutes
brackets: {ppo: 1, sac: 1}
