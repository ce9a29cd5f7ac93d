# Any gymnax environment, JAX-native: env=gymnax env.id=<CartPole-v1, Pendulum-v1,
# MountainCar-v0, Acrobot-v1, ...> (docs/your-environment.md). Its reward is the term `reward`
# (base weight 1) plus what a jittable terms function adds beside it (base weight 0), checked
# by a jitted probe before anything trains. rejax's PPO and SAC train every seed of a
# configuration in one vmapped program (hpo_rs/algos/rejax_trainer.py); hyperparameters:
# conf/algo/<algo>.yaml, SB3's documented defaults.
name: ${hpo_rs.env_name:${.id}}  # records, folders and tables: the id, e.g. cartpole_v1
adapter: gymnax
trainer: rejax
id: ???  # a gymnax id (gymnax.registered_envs)
max_episode_steps: null  # null: the env's own limit (its params.max_steps_in_episode)
kwargs: {}  # the env's own constructor arguments
reward:
  # package.module:function(obs, action, next_obs, info) -> {term: scalar}, in jax.numpy
  # (hpo_rs/examples/mountain_car.py:energy_jax); null: the own reward alone
  terms_fn: null
  defaults: {}  # a term's default weight: 1.0 for `reward`, 0.0 for the function's terms
  weights: {}  # this run's weights (a sweep sets them); a term not named takes its default
  ranges: {}  # per-term search ranges; the rest by the paper's rule (as for env=gymnasium)
  scale: 1.0  # alpha; not searched
  normalization: none  # none or l1
task_objective:
  name: return  # the own, unshaped return
  direction: maximize
