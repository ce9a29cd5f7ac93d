# Reward scaling for SAC on Brax (protocol.md, appendix): the sampled weights are rescaled to
# the default L1 norm and alpha in [0, 10] multiplies the reward (the paper's main results).
# Applies where conf/reward_scaling/<env>_<algo>_explicit.yaml exists; elsewhere nothing.
name: explicit
