"""Search-space conversion, fidelity schedule, DEHB core, seeds for random weights."""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest
from ConfigSpace import Categorical, Float, Integer
from hydra_plugins.hpo_rs_sweeper._fidelity import FidelityError, make_schedule
from hydra_plugins.hpo_rs_sweeper._impl import draw_random_weights, format_value
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB, RandomSearch, derive_seed
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError, to_configspace

# ---- search spaces ---------------------------------------------------------------------------

TABLE = [
    ("interval(0.0, 10.0)", Float("p", (0.0, 10.0))),
    ("tag(log, interval(1e-6, 1e-2))", Float("p", (1e-6, 1e-2), log=True)),
    ("int(interval(1, 5))", Integer("p", (1, 5))),
    ("tag(log, int(interval(1, 64)))", Integer("p", (1, 64), log=True)),
    ("choice(32, 64, 128)", Categorical("p", [32, 64, 128])),
    ("choice(a, b)", Categorical("p", ["a", "b"])),
    ("range(1, 4)", Categorical("p", [1, 2, 3])),
    ("32,64", Categorical("p", [32, 64])),
    ({"type": "float", "lower": 0.1, "upper": 0.2, "log": True}, Float("p", (0.1, 0.2), log=True)),
    ({"type": "int", "lower": 2, "upper": 9}, Integer("p", (2, 9))),
    ({"type": "categorical", "choices": [1, 2]}, Categorical("p", [1, 2])),
    ([0.5, 1.0], Categorical("p", [0.5, 1.0])),
]


@pytest.mark.parametrize(("spec", "expected"), TABLE)
def test_to_configspace_table(spec, expected):
    space = to_configspace({"p": spec}, seed=0)
    assert space["p"] == expected


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("interval(5.0, 1.0)", r"`p`: lower bound 5.0 > upper bound 1.0"),
        ("tag(log, interval(0.0, 1.0))", r"`p`: a log scale needs a lower bound > 0"),
        ("choice()", r"`p`"),
        ({"type": "categorical", "choices": []}, r"`p`: empty choice"),
        ({"type": "beta", "lower": 0, "upper": 1}, r"`p`: unknown type 'beta'"),
        ({"type": "float", "lower": 0}, r"`p`: a float needs `lower` and `upper`"),
        ("0.5", r"`p`: '0.5' is a fixed value"),
        ("interval(1.0, 1.0)", r"`p`: empty interval"),
        ("choice(1, 1)", r"`p`: duplicate choices"),
    ],
)
def test_invalid_spaces_name_the_parameter(spec, message):
    with pytest.raises(SearchSpaceError, match=message):
        to_configspace({"p": spec}, seed=0)


def test_empty_space_is_an_error():
    with pytest.raises(SearchSpaceError, match="empty search space"):
        to_configspace({}, seed=0)


# ---- fidelity schedule -----------------------------------------------------------------------


def test_paper_schedules():
    ppo = make_schedule(1_000_000, None, 3, 1024)
    assert ppo.budgets == (111_616, 333_824, 1_000_000)
    assert [ppo.bracket_sizes(s) for s in (2, 1, 0)] == [(9, 3, 1), (3, 1), (3,)]
    assert ppo.total_full_budget_equivalents(50) == 133
    sac = make_schedule(500_000, None, 3, 1)
    assert sac.budgets == (55_556, 166_667, 500_000)
    assert sac.total_full_budget_equivalents(30) == 80
    assert [sac.bracket_s(i) for i in range(5)] == [2, 1, 0, 2, 1]


@pytest.mark.parametrize("case", range(60))
def test_schedule_properties(case):
    rng = random.Random(case)
    max_budget = rng.choice([10, 90, 1000, 9000, 123_457, 1_000_000, 5_242_880])
    eta = rng.choice([2, 3, 4])
    quantum = rng.choice([1, 1, 8, 1024, 2048])
    min_budget = rng.choice([None, max(1, max_budget // rng.choice([2, 5, 9, 27]))])
    schedule = make_schedule(max_budget, min_budget, eta, quantum)
    budgets = schedule.budgets
    assert budgets[-1] == max_budget  # ends exactly at max
    assert all(a < b for a, b in itertools.pairwise(budgets))  # strictly increasing
    assert all(b % quantum == 0 for b in budgets[:-1])  # on the rollout quantum
    assert all(isinstance(b, int) and b >= 1 for b in budgets)
    for s in range(schedule.s_max + 1):
        sizes = schedule.bracket_sizes(s)
        assert len(sizes) == s + 1 and sizes[-1] >= 1
        assert all(a >= b for a, b in itertools.pairwise(sizes))


def test_schedule_errors():
    with pytest.raises(FidelityError, match="eta"):
        make_schedule(100, None, 1, 1)
    with pytest.raises(FidelityError, match=r"fidelity\.min"):
        make_schedule(100, 200, 3, 1)
    with pytest.raises(FidelityError, match="quantum"):
        make_schedule(100, None, 3, 0)


# ---- DEHB core -------------------------------------------------------------------------------


def _run(optimizer, fn):
    n = 0
    while not optimizer.is_finished():
        trial = optimizer.ask()
        assert trial is not None, "sequential ask/tell never waits"
        optimizer.tell(trial.trial_id, fn(trial.config, trial.budget))
        n += 1
    return n


def _branin(c, budget):
    x, y = c["x"], c["y"]
    return (
        (y - 5.1 / (4 * np.pi**2) * x**2 + 5 / np.pi * x - 6) ** 2
        + 10 * (1 - 1 / (8 * np.pi)) * np.cos(x)
        + 10
        + 30 / budget
    )


def _space():
    return to_configspace({"x": "interval(-5.0, 10.0)", "y": "interval(0.0, 15.0)"}, seed=0)


def test_same_seed_same_trials_and_budget_accounting():
    schedule = make_schedule(900, None, 3, 1)
    a, b = (DEHB(_space(), schedule, 7, max_brackets=6) for _ in range(2))
    assert _run(a, _branin) == _run(b, _branin) == 2 * (13 + 4 + 3)
    assert [t.vector for t in a.trials.values()] == [t.vector for t in b.trials.values()]
    c = DEHB(_space(), schedule, 8, max_brackets=6)
    _run(c, _branin)
    assert [t.vector for t in c.trials.values()] != [t.vector for t in a.trials.values()]
    cost = sum(t.budget for t in a.trials.values()) / 900
    assert cost == pytest.approx(schedule.total_full_budget_equivalents(6)) == 16
    best, fitness = a.incumbent()
    assert best.rung == schedule.s_max  # the incumbent is taken at the maximum fidelity only
    _, any_fitness = a.incumbent(any_fidelity=True)
    assert any_fitness <= fitness


def test_dehb_beats_random_sampling_on_branin():
    schedule = make_schedule(900, None, 3, 1)
    finals = []
    for seed in range(5):
        opt = DEHB(_space(), schedule, seed, max_brackets=30)
        _run(opt, _branin)
        finals.append(opt.incumbent()[1])
    # optimum 0.398 + 30/900; random search with 80 full-budget samples reaches about 1-2
    assert np.median(finals) < 2.0


def test_discrete_space_with_duplicates_runs_many_brackets():
    space = to_configspace({"a": "choice(1, 2)", "b": "choice(x, y)"}, seed=0)
    schedule = make_schedule(27, None, 3, 1)
    opt = DEHB(space, schedule, 0, max_brackets=7)
    n = _run(opt, lambda c, b: float(c["a"]) + (c["b"] == "y") + 1 / b)
    assert n == 13 + 4 + 3 + 13 + 4 + 3 + 13
    configs = [tuple(sorted(t.config.items())) for t in opt.trials.values()]
    assert len(set(configs)) <= 4 < len(configs)  # duplicates everywhere, ids keep them apart
    assert opt.incumbent()[0].config == {"a": 1, "b": "x"}


def test_promotions_wait_for_the_whole_rung():
    opt = DEHB(_space(), make_schedule(900, None, 3, 1), 0, max_brackets=1)
    first = [opt.ask() for _ in range(9)]
    assert opt.ask() is None and opt.next_budget() is None  # rung 1 waits; no more brackets
    for trial in first[:-1]:
        opt.tell(trial.trial_id, 1.0)
    assert opt.ask() is None  # the last job of the rung is still out
    opt.tell(first[-1].trial_id, 0.5)
    promoted = opt.ask()
    assert promoted.budget == 300 and promoted.origin == "promotion"
    assert promoted.vector == first[-1].vector  # the best of the rung goes first


def test_tell_errors():
    opt = DEHB(_space(), make_schedule(900, None, 3, 1), 0, max_brackets=1)
    trial = opt.ask()
    with pytest.raises(KeyError):
        opt.tell(99, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        opt.tell(trial.trial_id, float("nan"))
    opt.tell(trial.trial_id, 1.0)
    with pytest.raises(ValueError, match="already told"):
        opt.tell(trial.trial_id, 1.0)


def test_random_search_has_the_same_interface():
    opt = RandomSearch(_space(), make_schedule(900, None, 3, 1), 0, max_trials=5)
    assert _run(opt, _branin) == 5
    assert all(t.budget == 900 for t in opt.trials.values())


# ---- random reward weights -------------------------------------------------------------------


def test_derive_seed_depends_on_explicit_inputs_only():
    a = derive_seed({"lr": 0.001, "batch": 64}, 0)
    assert a == derive_seed({"batch": 64, "lr": 0.001}, 0)  # order does not matter
    assert a == derive_seed({"batch": 64.0, "lr": 0.001}, 0)  # nor the spelling of a number
    assert a != derive_seed({"batch": 64, "lr": 0.002}, 0)
    assert a != derive_seed({"batch": 64, "lr": 0.001}, 1)
    assert a == 2103538433  # pinned: changing the derivation would change every DEHB/RS weight


def test_random_weights_are_per_configuration():
    spec = {"env.reward.weights.distance": [0.0, 10.0], "env.reward.weights.legs": [0.0, 1.0]}
    w1 = draw_random_weights(spec, {"lr": 0.1}, 0)
    assert w1 == draw_random_weights(spec, {"lr": 0.1}, 0)
    assert w1 != draw_random_weights(spec, {"lr": 0.2}, 0)
    assert 0 <= w1["env.reward.weights.legs"] <= 1


def test_override_values_are_hydra_grammar():
    assert format_value(0.1) == "0.1" and format_value(64) == "64" and format_value(True) == "true"
    assert format_value("auto") == "auto" and format_value("a b") == "'a b'"
