# Minutes on a laptop. Every step count of the baseline (training steps, learning starts,
# evaluation interval) scales by the most specific of `<env>_<algo>`, `<env>`, `<algo>`,
# `default`.
# Measured on a 2-core CPU: SBX PPO ~2,200 env steps/s, SBX SAC 80-120 (update-bound).
name: smoke
step_scale:
  ppo: 0.09  # LunarLander: 1e6 -> 90k steps, eval every 7.2k
  sac: 0.012  # LunarLander: 5e5 -> 6k steps (rungs 667/2k/6k), learning starts 120, eval every 300
  ant_ppo: 0.0625  # 5,242,880 -> 327,680 steps: one Brax PPO update at the paper's batch
  humanoid_ppo: 0.0625
  ant_sac: 0.012  # 62,915 steps (~3 min of Brax SAC on 2 CPU cores)
  humanoid_sac: 0.012
  wipe_sac: 0.0008  # 1.25e6 -> 1,000 steps (~40 steps/s), learning starts 1, eval every 100
eval_episodes: {default: 8, wipe: 2}  # a Wipe episode is up to 500 slow steps
final_eval_episodes: {default: 16, wipe: 4}
