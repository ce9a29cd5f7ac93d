# SAC on humanoid, explicit scaling: weights rescaled to the defaults' L1 norm (6.35), alpha searched.
scaling: explicit
normalization: l1
l1_norm: 6.35
scale: 5.0  # the SAC baseline's alpha
scale_range: [0.0, 10.0]
