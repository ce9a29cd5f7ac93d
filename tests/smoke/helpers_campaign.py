"""The miniature campaign the campaign tests and benchmark share (not a test module).

LunarLander SAC, the baseline and DEHB-free random search over hyperparameters (2 trials at
the full, tiny budget), 2 optimisation runs, 2 evaluation seeds; every number scaled down so
a whole campaign takes a few minutes. A training is 250 SAC steps (learning starts 5, an
evaluation every 125 steps): about 15 s on 2 cores, most of it start-up and
compilation. Later `key=value` items override earlier ones.
"""

TINY = [
    "algorithms=[sac]",
    "experiments=[base/base,dehb/base]",
    "optimisation_seeds=[1,2]",
    "evaluation_seeds=[11,12]",
    "overrides=[budget.step_scale.sac=0.0005,algo.eval_every_steps=250000,"
    "budget.eval_episodes=2,budget.final_eval_episodes=2]",
    "sweep_overrides=[hydra/sweeper=random,hydra.sweeper.limits.n_trials=2]",
    "workers=2",
]
