# Any Brax environment: env=brax env.name=<hopper, walker2d, halfcheetah, ...>
# (docs/your-environment.md). Its terms are the `state.metrics` starting with reward_ (or
# `env.reward.terms`), checked by a jitted probe to sum to the reward; default weights give
# the env's own reward. Brax PPO and SAC; hyperparameters: conf/hparams/brax_<algo>.yaml.
# Ant and Humanoid are configurations of this adapter with the paper's terms (env=ant).
name: ???
adapter: brax
trainer: brax
id: ${.name}  # the Brax registry name
max_episode_steps: 1000
kwargs: {}  # the env's own constructor arguments: env.kwargs.ctrl_cost_weight=0.01
options:
  backend: generalized  # generalized (the paper's), spring, positional, mjx
  o_goal_metric: reward  # the metric whose episode sum is o_goal; reward: the own return
reward:
  terms: null  # null: every metric starting with reward_; or the list of metrics
  defaults: {}  # a term's default weight (1.0); where a metric enters the reward otherwise
  weights: {}  # this run's weights (a sweep sets them); a term not named takes its default
  ranges: {}  # per-term search ranges; the rest by the paper's rule (as for env=gymnasium)
  scale: 1.0  # alpha; not searched
  normalization: none  # none or l1
task_objective:
  name: return
  direction: maximize
