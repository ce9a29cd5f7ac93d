# @package _global_
# No inputs: for a sweeper other than hpo-rs's (Hydra's basic one), which would refuse them.
