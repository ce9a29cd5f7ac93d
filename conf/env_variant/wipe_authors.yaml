# The authors' code searched unit_wiped_reward in [20, 100], where robosuite's constraint
# (completion bonus > distance_multiplier) always holds.
reward:
  ranges:
    unit_wiped_reward: [20.0, 100.0]
