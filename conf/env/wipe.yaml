# Robosuite Wipe, Panda arm, OSC_POSE, 20 Hz, horizon 500 (protocol.md section 2). The weights
# are robosuite's own `task_config` keys, with robosuite's defaults; unknown keys are an error.
name: wipe
trainer: sbx
id: Wipe
max_episode_steps: 500  # robosuite's horizon
options:
  robot: Panda
  controller: BASIC  # robosuite 1.5's composite controller; its arm part is OSC_POSE
  arm: right  # the single arm's body part (the others would warn at every reset)
  control_freq: 20
evaluation_envs: 4  # env-bound: each robosuite env costs ~2 s to build; batching gains little
reward:
  weights:
    unit_wiped_reward: 50.0
    distance_multiplier: 5.0
    distance_th_multiplier: 5.0
    wipe_contact_reward: 0.01
    excess_force_penalty_mul: 0.05
    ee_accel_penalty: 0.0
    arm_limit_collision_penalty: -10.0
  # The paper's ranges. robosuite requires unit_wiped_reward * (wipe_contact_reward + 0.5) >
  # distance_multiplier, which parts of [0, 100] violate: such configurations fail, recorded and
  # not retried, before training. protocol=as_run narrows it to [20, 100] as the authors did.
  ranges:
    unit_wiped_reward: [0.0, 100.0]
    distance_multiplier: [0.0, 10.0]
    distance_th_multiplier: [0.0, 10.0]
    wipe_contact_reward: [0.0, 1.0]
    excess_force_penalty_mul: [0.0, 1.0]
    ee_accel_penalty: [0.0, 1.0]
    arm_limit_collision_penalty: [-100.0, 0.0]
  scale: 1.0  # alpha; not searched for Wipe
  # robosuite: multiply by horizon / best possible return, a factor that depends on the weights
  # (0.028161 at the defaults), as the study ran it; none: the raw weighted sum times alpha.
  normalization: robosuite
task_objective:
  name: amount_wiped  # 1.408 per wiped peg + 0.718 when all 100 are gone (max ~141.5)
  direction: maximize
