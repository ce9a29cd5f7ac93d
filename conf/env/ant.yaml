# Brax Ant (protocol.md section 2) on upstream `brax.envs`, unmodified. Reward =
# alpha * (forward * x_velocity + healthy * 1 - ctrl * sum(a^2)), recomposed from the terms
# Brax logs in `state.metrics`; o_goal = the episode's summed x_velocity (distance travelled).
name: ant
adapter: brax
trainer: brax
id: ant
max_episode_steps: 1000
options:
  # Physics pipeline: generalized (the paper's), spring, positional or mjx. On 2 CPU cores
  # spring and mjx train Ant PPO about 2x faster than generalized, but are other physics.
  backend: generalized
  unit_weights: {ctrl_cost_weight: 1.0, healthy_reward: 1.0}  # each logged term is then raw
  terms: {forward: reward_forward, healthy: reward_survive, ctrl: reward_ctrl}
  o_goal_metric: x_velocity
reward:
  weights: {forward: 1.0, healthy: 1.0, ctrl: 0.5}  # upstream's defaults
  ranges: {forward: [0.0, 10.0], healthy: [0.0, 10.0], ctrl: [0.0, 1.0]}
  scale: 1.0  # alpha: 1 for PPO; SAC: see conf/reward_scaling/
  normalization: none  # of the weights (Brax SAC: l1, see conf/reward_scaling/)
task_objective:
  name: distance  # sum of forward velocity until the ant falls or 1000 steps
  direction: maximize
