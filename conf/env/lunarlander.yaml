# Gymnasium LunarLander, continuous (protocol.md section 2). Weights are multipliers on the
# upstream shaping terms (1.0 = upstream; the paper's 100/100/100/10 units are display only).
name: lunarlander
trainer: sbx
id: LunarLanderContinuous-v3
max_episode_steps: 1000
reward:
  weights: {distance: 1.0, velocity: 1.0, tilt: 1.0, legs: 1.0}
  # Search ranges (paper: [0, 10^n] with n the smallest integer above the default's magnitude;
  # in multiplier units every term's range is [0, 10]).
  ranges: {distance: [0.0, 10.0], velocity: [0.0, 10.0], tilt: [0.0, 10.0], legs: [0.0, 10.0]}
  scale: 1.0  # alpha; not searched for LunarLander
  normalization: none  # of the weights: none here
task_objective:
  name: landing_time  # episode length if the lander came to rest, else time_limit
  direction: minimize
  time_limit: 1000
