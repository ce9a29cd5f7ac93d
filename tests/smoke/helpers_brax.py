"""Brax at a tiny scale for CLI tests (imported by them, not a test module).

8 or 16 envs, 100-step episodes (set by the tests); one PPO update is 8 x 4 unrolls of 5 steps.
Step counts are written before the smoke budget's scale (PPO x0.0625, SAC x0.012).
"""

BRAX_TINY = {
    "ppo": (
        "algo.n_envs=8",
        "algo.batch_size=8",
        "algo.n_minibatches=4",
        "algo.eval_every_steps=10240",  # every 640 steps
    ),
    "sac": (
        "algo.n_envs=16",
        "algo.batch_size=64",
        "algo.gradient_steps=2",
        "algo.learning_starts=2000",  # 24 warm-up steps
        "algo.buffer_size=10000",
        "algo.eval_every_steps=40000",  # every 480 steps
    ),
}
