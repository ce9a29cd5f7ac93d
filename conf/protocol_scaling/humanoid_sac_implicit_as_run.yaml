# Humanoid SAC, implicit scaling, as run: alpha = 1, and (by the same inverted test as the
# explicit case) the weights ARE rescaled to the defaults' L1 norm, 6.35.
normalization: l1
l1_norm: 6.35
