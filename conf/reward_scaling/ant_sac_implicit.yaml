# SAC on ant, implicit scaling: alpha = 1, ranges times the defaults' L1 norm (2.5).
scaling: implicit
normalization: none
scale: 1.0
ranges: {forward: [0.0, 25.0], healthy: [0.0, 25.0], ctrl: [0.0, 2.5]}
