# Reward scaling for SAC on Brax: alpha fixed to 1, weight ranges widened by the default L1
# norm. Only where conf/reward_scaling/<env>_<algo>_implicit.yaml exists (an error elsewhere).
name: implicit
