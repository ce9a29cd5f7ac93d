"""The plan in-process: what `fidelity_schedule.yaml` says, and each refusal before any job.

The sweeps of `test_sweeps.py` check these refusals end to end, in job processes; these tests
reach `plan()` itself, so a dropped check or a wrong record fails here in a second.
"""

from __future__ import annotations

import re
from dataclasses import replace

import pytest
from hydra_plugins.hpo_rs_sweeper._plan import (
    draw_random_weights,
    plan,
    split_arguments,
    trial_overrides,
)
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError
from hydra_plugins.hpo_rs_sweeper._trials import Trial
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
        "seeds": [1, 2],
        "seed_key": "seed",
        "fidelity_key": "budget_steps",
        "direction": "minimize",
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


def test_a_value_holding_an_equals_sign_stays_whole():
    fixed, sweeps = split_arguments(["x=choice('a=b=c',d)", "y='k=v'"])
    assert sweeps == {"x": "choice('a=b=c',d)"} and fixed == ["y='k=v'"]
    with pytest.raises(SearchSpaceError, match=r"^`x` is in the search space"):
        plan("dehb", _conf(), ["x='a=b'"])


def test_a_fixed_value_counts_as_derived_only_when_it_changes_the_space():
    def without(override):  # the space as it would be without this override
        return {**SPACE, "x": "interval(0.0, 2.0)"} if override == "x=2.0" else dict(SPACE)

    plan("dehb", _conf(), ["x=2.0"], params_without=without)
    with pytest.raises(SearchSpaceError, match="`x` is in the search space"):
        plan("dehb", _conf(), ["x=3.0"], params_without=without)


def test_a_path_check_goes_on_past_an_added_key_and_takes_a_null_value_as_present():
    task = OmegaConf.create({"x": None, "n": 1})
    names = {"+new": "choice(1, 2)", **SPACE, "m": "choice(1, 2)"}  # `+new` checked first
    with pytest.raises(SearchSpaceError, match=r"^`m`: no such key"):
        plan("dehb", replace(_conf(), params=names), [], task_config=task)
    plan("dehb", _conf(), [], task_config=task)


def test_a_space_of_one_configuration_is_refused_with_what_to_do_instead():
    conf = replace(_conf(), params={"n": "choice(1)", "m": "choice(x)"})
    expected = (
        "every parameter of the search space has one value (['m', 'n']): the sweep would train "
        "one configuration over and over; give a parameter a range, or run that configuration "
        "once without -m"
    )
    with pytest.raises(SearchSpaceError, match=f"^{re.escape(expected)}$"):
        plan("dehb", conf, [])


def test_the_fidelitys_lowest_budget_shapes_the_schedule():
    record = plan("dehb", _conf(fidelity={"max": 90, "min": 30}), []).record
    assert record["budgets"] == [30, 90] and record["rungs"] == ["max/3", "max"]


def test_random_search_runs_the_trials_the_brackets_would_pay_for():
    base = {"fidelity": {"max": 90}, "limits": {"brackets": 3}, "seeds": {"values": [1, 2]}}
    conf = replace(typed_conf("random", OmegaConf.create(base)), params=SPACE)
    planned = plan("random", conf, [])
    assert planned.n_trials == 8  # 3 brackets cost 1440 steps: 8 full-budget trials of 2 seeds
    optimizer, asked = planned.new_optimizer(), 0
    while optimizer.next_budget() is not None and asked < 20:
        optimizer.tell(optimizer.ask().trial_id, 1.0)
        asked += 1
    assert asked == 8


def test_a_resume_takes_its_warm_start_from_the_journal_not_the_sources():
    journaled = [{"x": 0.25, "n": 2}]
    conf = _conf(warm_start=["gone/optimization_results.yaml"])  # read again, it would fail
    assert plan("dehb", conf, [], journaled_warm_start=journaled).warm_start == (
        {"x": 0.25, "n": 2},
    )


def test_random_weights_depend_on_the_sweep_seed_and_may_be_fixed():
    spec = {"w": [0.0, 1.0], "fixed": [0.5, 0.5]}
    one, other = draw_random_weights(spec, {"x": 0.1}, 1), draw_random_weights(spec, {"x": 0.1}, 2)
    assert one["w"] != other["w"] and one["fixed"] == other["fixed"] == 0.5
    with pytest.raises(ValueError, match=r"^`hydra.sweeper.random_weights.w`: low 2.0 > high 1.0$"):
        draw_random_weights({"w": [2, 1]}, {"x": 0.1}, 1)
    trial = Trial(0, 0, 0, 10, (0.1,), {"x": 0.1}, "random")
    seeded = [trial_overrides(trial, _conf(random_weights={"w": [0, 1]}, seed=s)) for s in (1, 2)]
    assert seeded[0][1] != seeded[1][1] and seeded[0][1].startswith("w=")


@pytest.mark.parametrize(
    ("value", "written"),
    [
        (False, "false"),
        (True, "true"),
        ("snake_case", "snake_case"),
        ("v1.5", "v1.5"),
        ("two words", "'two words'"),
        ("it's", "'it\\'s'"),
        ("a-b", "'a-b'"),
        ("12", "'12'"),  # a string choice that Hydra would read as a number
        ("true", "'true'"),
        ("1e3", "'1e3'"),
    ],
)
def test_a_value_is_written_bare_where_hydra_reads_it_so_else_quoted(value, written):
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra_plugins.hpo_rs_sweeper._plan import format_value

    assert format_value(value) == written
    parsed = OverridesParser.create().parse_override(f"key={written}").value()
    assert parsed == value  # what the job reads back is the value asked


@pytest.mark.parametrize("override", ["++x=0.5", "Xgain=0.5", "+Xgain=0.5"])
def test_a_fixed_value_is_refused_whatever_its_prefix_and_name(override):
    conf = replace(_conf(), params={**SPACE, "Xgain": "interval(0.0, 1.0)"})
    key = override.lstrip("+").partition("=")[0]
    with pytest.raises(SearchSpaceError, match=rf"^`{key}` is in the search space"):
        plan("dehb", conf, [override])


def test_a_warm_start_through_the_plan_leaves_the_drawn_weights_to_this_sweep(tmp_path):
    source = tmp_path / "earlier.yaml"
    source.write_text("- {x: 0.25, n: 2, w: 0.7}\n")  # an earlier sweep's trial with its weight
    conf = _conf(random_weights={"w": [0, 1]}, warm_start=[str(source)])
    assert plan("dehb", conf, []).warm_start == ({"x": 0.25, "n": 2},)
