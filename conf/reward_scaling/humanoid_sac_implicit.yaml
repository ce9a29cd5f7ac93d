# SAC on humanoid, implicit scaling: alpha = 1, ranges times the defaults' L1 norm (6.35).
scaling: implicit
normalization: none
scale: 1.0
ranges: {forward: [0.0, 63.5], healthy: [0.0, 63.5], ctrl: [0.0, 6.35]}
