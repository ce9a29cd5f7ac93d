"""Every trainer trains within one unit of its budget and never past it (issue 15.3).

For every (env, algo) pair, both protocols, every rung of the sweep's schedule and every batch
choice of the composed search space, the env steps the library will run are computed with
the library's own loop arithmetic (SB3's `learn`, Brax's epochs), not by training. The CLI
tests train a few of these combinations for real.
"""

from __future__ import annotations

import itertools
import re

import pytest
from hydra_plugins.hpo_rs_sweeper.api import make_schedule

from hpo_rs.algos.base import evaluation_count
from hpo_rs.algos.brax_trainer import brax_schedule, to_brax_kwargs
from hpo_rs.algos.sbx_trainer import sbx_total_timesteps
from hpo_rs.spec import build_run_spec

PAIRS = [
    ("lunarlander", "ppo"),
    ("lunarlander", "sac"),
    ("ant", "ppo"),
    ("ant", "sac"),
    ("humanoid", "ppo"),
    ("humanoid", "sac"),
    ("wipe", "sac"),
]
CASES = list(itertools.product(PAIRS, ("as_printed", "as_run"), ("hpo", "combined_rs")))


def _sb3_trains(total_timesteps: int, unit: int) -> int:
    """SB3's `learn`: `while num_timesteps < total_timesteps`, one whole unit per iteration."""
    steps = 0
    while steps < total_timesteps:
        steps += unit
    return steps


def _brax_trains(algo: str, kwargs: dict, num_timesteps: int, num_evals: int) -> int:
    """Brax's epochs (brax/training/agents/{ppo,sac}/train.py): each rounded up to whole units."""
    epochs = max(num_evals - 1, 1)
    if algo == "ppo":
        unit = kwargs["batch_size"] * kwargs["unroll_length"] * kwargs["num_minibatches"]
        return epochs * -(-num_timesteps // (epochs * unit)) * unit
    envs = kwargs["num_envs"]
    prefill = -(-kwargs["min_replay_size"] // envs) * envs
    return prefill + epochs * -(-(num_timesteps - prefill) // (epochs * envs)) * envs


@pytest.mark.parametrize(("pair", "protocol", "search"), CASES)
def test_every_rung_and_batch_choice_trains_within_one_unit(
    compose_config, compose_sweeper, pair, protocol, search
):
    env, algo = pair
    base = [f"env={env}", f"algo={algo}", f"protocol={protocol}", f"search={search}"]
    sweeper = compose_sweeper(*base)
    fidelity = sweeper["fidelity"]
    schedule = make_schedule(fidelity["max"], fidelity["min"], fidelity["eta"], fidelity["quantum"])
    space = sweeper["params"]["algo.batch_size"]  # derived (a dict) or written (a sweep string)
    choices = space["choices"] if isinstance(space, dict) else re.findall(r"\d+", space)
    batches = [int(b) for b in choices]
    assert len(batches) >= 3
    checked = 0
    for budget, batch in itertools.product(schedule.budgets, batches):
        overrides = [*base, f"budget_steps={budget}", f"algo.batch_size={batch}"]
        spec = build_run_spec(compose_config(*overrides))
        if spec.env.trainer == "brax":
            kwargs = to_brax_kwargs(spec.algo)
            steps, evals = brax_schedule(budget, algo, kwargs, evaluation_count(spec))
            trained = _brax_trains(algo, kwargs, steps, evals + 1)
            unit = (
                batch * kwargs["unroll_length"] * kwargs["num_minibatches"]
                if algo == "ppo"
                else kwargs["num_envs"]
            )
        else:
            unit = spec.algo.hyperparameters.rollout_steps
            trained = _sb3_trains(sbx_total_timesteps(budget, spec.algo), unit)
        assert budget - unit < trained <= budget, (budget, batch, trained, unit)
        checked += 1
    assert checked == len(schedule.budgets) * len(batches)


def test_sb3_alone_would_train_past_the_budget(compose_config):
    """The reason for the rule: the paper's full budget is no multiple of a PPO rollout."""
    spec = build_run_spec(compose_config("algo=ppo"))  # 1e6 steps, rollouts of 1024
    assert _sb3_trains(spec.budget_steps, spec.algo.hyperparameters.rollout_steps) == 1_000_448
    assert _sb3_trains(sbx_total_timesteps(spec.budget_steps, spec.algo), 1024) == 999_424
