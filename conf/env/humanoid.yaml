# Brax Humanoid (protocol.md section 2) on upstream `brax.envs`, unmodified. Reward =
# alpha * (forward * x_velocity + healthy * 1 - ctrl * sum(a^2)), recomposed from the terms
# Brax logs in `state.metrics`; o_goal = the episode's summed x_velocity (distance travelled).
name: humanoid
adapter: brax
trainer: brax
id: humanoid
max_episode_steps: 1000
options:
  backend: generalized  # the paper's; spring, positional and mjx are faster, other physics
  unit_weights: {forward_reward_weight: 1.0, ctrl_cost_weight: 1.0, healthy_reward: 1.0}
  terms: {forward: forward_reward, healthy: reward_alive, ctrl: reward_quadctrl}
  o_goal_metric: x_velocity
reward:
  weights: {forward: 1.25, healthy: 5.0, ctrl: 0.1}  # upstream's defaults
  ranges: {forward: [0.0, 10.0], healthy: [0.0, 10.0], ctrl: [0.0, 1.0]}
  scale: 1.0  # alpha: 1 for PPO; SAC: see conf/reward_scaling/
  normalization: none  # of the weights (Brax SAC: l1, see conf/reward_scaling/)
task_objective:
  name: distance
  direction: maximize
