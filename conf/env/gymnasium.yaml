# Any Gymnasium environment whose reward is a sum of named terms: env=gymnasium env.id=<id>
# (docs/your-environment.md). Its terms come from the step's `info` (the keys reward_*, as
# the MuJoCo v5 environments report them) or from a terms function; a seeded probe rollout
# checks that they sum to the reward before anything trains. Default weights: the env's own
# reward, bit for bit. SBX PPO and SAC; hyperparameters: conf/algo/<algo>.yaml.
name: ${hpo_rs.env_name:${.id}}  # records, folders and tables: the id, e.g. hopper_v5
adapter: gymnasium
trainer: sbx
id: ???  # a registered id (Hopper-v5), or package.module:EnvId-v0 (Gymnasium imports it)
max_episode_steps: null  # null: the registration's own time limit
kwargs: {}  # the env's own constructor arguments: env.kwargs.ctrl_cost_weight=0.05
reward:
  terms: null  # null: every info key starting with reward_; or the list of info keys
  terms_fn: null  # package.module:function(obs, action, next_obs, info) -> {term: value}
  # A term's default weight: 1.0 for a term of the env's reward, 0.0 for one a terms function
  # adds beside the own reward (which is then the term `reward`).
  defaults: {}
  weights: {}  # this run's weights (a sweep sets them); a term not named takes its default
  # Per-term search ranges; every other term by the paper's rule: [0, 10^n], n the smallest
  # integer above the default's magnitude (1 -> [0, 10]); [0, 10] for a default of 0.
  ranges: {}
  scale: 1.0  # alpha; not searched
  normalization: none  # of the weights: none or l1
task_objective:
  name: return  # return (the own, unshaped return) | info (an info key) | function
  direction: maximize
  key: null  # info: the key (is_success, x_position)
  aggregate: last  # info: last | sum | mean | max | min over the episode's steps
  function: null  # function: package.module:function(rewards, infos) -> number
  failure_value: null  # info: o_goal of an episode that never reported the key
