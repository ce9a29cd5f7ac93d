"""The plan in-process: what `fidelity_schedule.yaml` says, and each refusal before any job.

The sweeps of `test_sweeps.py` check these refusals end to end, in job processes; these tests
reach `plan()` itself, so a dropped check or a wrong record fails here in a second.
"""

from __future__ import annotations

import re
from dataclasses import replace

import pytest
from hydra_plugins.hpo_rs_sweeper._plan import plan, split_arguments
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError
from hydra_plugins.hpo_rs_sweeper.config import typed_conf
from omegaconf import OmegaConf

SPACE = {"x": "interval(0.0, 1.0)", "n": "choice(1, 2)"}


def _conf(**raw):
    base = {"fidelity": {"max": 90}, "limits": {"brackets": 3}, "seeds": {"values": [1, 2]}}
    conf = typed_conf("dehb", OmegaConf.create(base | raw))
    return replace(conf, params=SPACE)


def test_the_schedule_record_is_the_protocols_schedule_written_out():
    record = plan("dehb", _conf(), []).record
    # eta 3 over budgets 10/30/90: three brackets s = 2, 1, 0 (Hyperband's sizes)
    assert record == {
        "algorithm": "dehb",
        "eta": 3,
        "rungs": ["max/9", "max/3", "max"],
        "budgets": [10, 30, 90],
        "bracket_sizes": {"s=2": [9, 3, 1], "s=1": [3, 1], "s=0": [3]},
        "n_seeds": 2,
        "n_brackets": 3,
        "total_full_budget_equivalents": (270 + 180 + 270) / 90,
        "total_env_steps": (270 + 180 + 270) * 2,
    }


def test_a_sweep_on_the_command_line_joins_the_space_and_the_rest_is_fixed():
    fixed, sweeps = split_arguments(["a=1", "+b=x", "lr=0.1,0.2", "c=interval(0, 1)", "~d"])
    assert fixed == ["a=1", "+b=x", "~d"]
    assert sweeps == {"lr": "0.1,0.2", "c": "interval(0, 1)"}


@pytest.mark.parametrize("override", ["x=0.5", "+x=0.5", "~x"])
def test_a_fixed_value_of_a_searched_parameter_is_refused_naming_it(override):
    with pytest.raises(
        SearchSpaceError, match=rf"^`x` is in the search space, .*{re.escape(repr(override))}"
    ):
        plan("dehb", _conf(), [override])
    plan("dehb", _conf(), ["y=0.5"])  # a key the space does not search is fine


def test_a_fixed_value_the_space_derives_from_is_kept():
    derives = {**SPACE, "x": "interval(0.0, 2.0)"}  # the override changes the space
    plan("dehb", _conf(), ["x=2.0"], params_without=lambda override: derives)
    with pytest.raises(SearchSpaceError, match="`x` is in the search space"):
        plan("dehb", _conf(), ["x=2.0"], params_without=lambda override: dict(SPACE))


def test_every_searched_and_drawn_path_must_exist_in_the_task_config():
    task = OmegaConf.create({"x": 0.1, "n": 1, "env": {"w": 1.0}})
    plan("dehb", _conf(), [], task_config=task)
    plan("dehb", replace(_conf(), params={**SPACE, "+new": "choice(1, 2)"}), [], task_config=task)
    with pytest.raises(SearchSpaceError, match=r"^`env\.missing`: no such key in the composed"):
        plan("dehb", _conf(random_weights={"env.missing": [0, 1]}), [], task_config=task)
    with pytest.raises(SearchSpaceError, match=r"^`m`: no such key"):
        plan("dehb", replace(_conf(), params={**SPACE, "m": "choice(1, 2)"}), [], task_config=task)


def test_a_parameter_both_searched_and_drawn_is_refused():
    with pytest.raises(SearchSpaceError, match=r"^\['x'\]: a parameter cannot be both searched"):
        plan("dehb", _conf(random_weights={"x": [0, 1], "w": [0, 1]}), [])


def test_a_space_of_fixed_values_sweeps_when_it_draws_weights():
    conf = replace(_conf(random_weights={"w": [0, 1]}), params={"n": "choice(1)"})
    assert plan("dehb", conf, []).params == {"n": "choice(1)"}


@pytest.mark.parametrize(("limit", "refused"), [(19, True), (20, False), (21, False)])
def test_an_env_step_limit_below_one_trial_is_refused_at_its_boundary(limit, refused):
    conf = _conf(limits={"brackets": 3, "env_steps": limit})  # one trial: 10 steps x 2 seeds
    if refused:
        with pytest.raises(
            ValueError,
            match=r"\(19\) is less than one trial at the lowest budget "
            r"\(10 x 2 seeds = 20\): the sweep would run nothing",
        ):
            plan("dehb", conf, [])
    else:
        assert plan("dehb", conf, []).total_env_steps == limit
