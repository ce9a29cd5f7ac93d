"""Search-space conversion, fidelity schedule, DEHB core, seeds for random weights."""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
import os
import random
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from ConfigSpace import Categorical, Float, Integer
from hydra_plugins.hpo_rs_sweeper._fidelity import FidelityError, make_schedule
from hydra_plugins.hpo_rs_sweeper._kinds import HIGHER_RUNG_KINDS, KindShares, kind_of
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._plan import draw_random_weights, format_value, plan
from hydra_plugins.hpo_rs_sweeper._random_search import RandomSearch
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError, to_configspace
from hydra_plugins.hpo_rs_sweeper._trials import derive_seed, vector_to_config
from hydra_plugins.hpo_rs_sweeper._warm_start import load_configurations, to_vector
from hydra_plugins.hpo_rs_sweeper.config import typed_conf
from hydra_plugins.hpo_rs_sweeper.files import (
    LockLostError,
    SweepLockedError,
    sweep_lock,
    write_atomic,
)
from omegaconf import OmegaConf

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from mf_problems import PROBLEMS  # the benchmark's problems (no project imports)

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


CONDITIONAL = {
    "mode": "choice(a, b, c)",
    "x": "interval(0.0, 1.0)",
    "z": {"type": "float", "lower": 0.0, "upper": 1.0, "when": {"mode": ["b", "c"]}},
    "w": {"type": "int", "lower": 1, "upper": 4, "when": {"mode": "c", "k": [True]}},
    "k": [True, False],
}


def test_a_conditional_parameter_is_absent_where_its_condition_fails():
    space = to_configspace(CONDITIONAL, seed=0)
    names = sorted(CONDITIONAL)  # the vector's dimensions: every parameter, in name order
    assert names == ["k", "mode", "w", "x", "z"]

    def config(k: float, mode: float, w: float = 0.5, x: float = 0.5, z: float = 0.5) -> dict:
        return vector_to_config(space, np.array([k, mode, w, x, z]))

    assert config(0.1, 0.1) == {"k": True, "mode": "a", "x": 0.5}  # z and w inactive
    assert set(config(0.1, 0.5)) == {"k", "mode", "x", "z"}  # mode b: z only
    assert set(config(0.9, 0.9)) == {"k", "mode", "x", "z"}  # mode c, but k is False
    assert set(config(0.1, 0.9)) == {"k", "mode", "w", "x", "z"}  # both of w's conditions
    # vectors that differ only where a parameter is inactive are one configuration
    assert config(0.1, 0.1, w=0.0, z=0.0) == config(0.1, 0.1, w=1.0, z=1.0)


WARM_SPACE = {"x": "interval(-5.0, 10.0)", "n": "int(interval(1, 8))", "c": "choice(a, b, c)"}
WARM = [{"x": 3.25, "n": 5, "c": "b"}, {"x": -4.5, "n": 1, "c": "c"}]


@pytest.mark.parametrize("optimizer", ["dehb", "random"])
def test_a_warm_start_is_asked_first_exactly(optimizer):
    space = to_configspace(WARM_SPACE, seed=0)
    schedule = make_schedule(81, None, 3, 1)
    if optimizer == "dehb":
        opt = DEHB(space, schedule, 0, max_brackets=3)
    else:
        opt = RandomSearch(space, schedule, 0, max_trials=10)
    opt.warm_start([to_vector(c, space) for c in [*WARM, WARM[0]]])  # a repeat is not re-asked
    trials = [opt.ask() for _ in range(4)]
    assert [t.origin for t in trials] == ["warm_start", "warm_start", "random", "random"]
    for trial, given in zip(trials, WARM, strict=False):
        assert trial.config["n"] == given["n"] and trial.config["c"] == given["c"]
        assert trial.config["x"] == pytest.approx(given["x"], abs=1e-9)


def test_warm_start_sources_are_checked_against_the_space(tmp_path):
    space = to_configspace(WARM_SPACE, seed=0)
    good = tmp_path / "good.yaml"
    good.write_text("- {x: 3.25, n: 5, c: b}\n- {x: -4.5, n: 1, c: c}\n")
    assert load_configurations([str(good)], space) == WARM
    drawn = tmp_path / "drawn.yaml"  # a weight drawn per configuration is this sweep's to draw
    drawn.write_text("- {x: 3.25, n: 5, c: b, w: 0.3}\n")
    assert load_configurations([str(drawn)], space, frozenset({"w"})) == WARM[:1]
    results = tmp_path / "optimization_results.yaml"
    results.write_text("best_params: {x: 1.0, n: 2, c: a}\nbest_value: 3.0\n")
    assert load_configurations([str(results)], space) == [{"x": 1.0, "n": 2, "c": "a"}]
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    rows = [  # the highest budget first, then the best; failures left out; each config once
        {"trial_id": 0, "budget": 9, "fitness": 0.1, "status": "ok", "config": WARM[1]},
        {"trial_id": 1, "budget": 81, "fitness": 2.0, "status": "ok", "config": WARM[1]},
        {"trial_id": 2, "budget": 81, "fitness": 1.0, "status": "ok", "config": WARM[0]},
        {"trial_id": 3, "budget": 81, "fitness": 0.0, "status": "failed", "config": {"x": 0.0}},
    ]
    (sweep / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert load_configurations([str(sweep)], space) == [WARM[0], WARM[1]]
    for text, message in [
        ("- {x: 1.0, n: 2, c: a, lr: 0.1}", r"parameter `lr` is not in this sweep's search space"),
        ("- {x: 11.0, n: 2, c: a}", r"does not fit this sweep's search space"),
        ("- {x: 1.0, n: 2, c: d}", r"does not fit this sweep's search space"),
        ("- {x: 1.0, c: a}", r"does not fit this sweep's search space"),
        ("x: 1.0", r"expected a list of configurations"),
    ]:
        bad = tmp_path / "bad.yaml"
        bad.write_text(text + "\n")
        with pytest.raises(SearchSpaceError, match=message):
            load_configurations([str(bad)], space)
    with pytest.raises(SearchSpaceError, match="no such sweep dir or YAML file"):
        load_configurations([str(tmp_path / "nowhere")], space)
    empty = tmp_path / "empty.yaml"
    empty.write_text("[]\n")
    with pytest.raises(SearchSpaceError, match=r"`.*empty.yaml`: it holds no configuration"):
        load_configurations([str(empty)], space)
    failed = tmp_path / "failed"
    failed.mkdir()
    (failed / "trials.jsonl").write_text(json.dumps(rows[3]) + "\n")
    with pytest.raises(SearchSpaceError, match=r"none of its 1 trial\(s\) finished ok"):
        load_configurations([str(failed)], space)


def test_a_warm_start_from_a_sweep_that_has_not_stopped_says_so(tmp_path, caplog):
    space = to_configspace(WARM_SPACE, seed=0)
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    row = {"trial_id": 0, "budget": 9, "fitness": 0.1, "status": "ok", "config": WARM[0]}
    (sweep / "trials.jsonl").write_text(json.dumps(row) + "\n")
    journal = sweep / "sweeper_events.jsonl"
    for last, warned in (('{"type": "tell"}', True), ('{"type": "stop"}', False)):
        journal.write_text('{"type": "header"}\n' + last + "\n")
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            assert load_configurations([str(sweep)], space) == WARM[:1]
        said = [r.getMessage() for r in caplog.records if "has not stopped" in r.getMessage()]
        assert len(said) == (1 if warned else 0)
        assert all(m.endswith("taking the 1 trial(s) it had finished") for m in said)


@pytest.mark.parametrize(
    ("when", "message"),
    [
        ({"nope": ["a"]}, r"`z`: its condition names `nope`, which is not another parameter"),
        ({"z": ["a"]}, r"`z`: its condition names `z`"),
        ({"x": [0.5]}, r"`z`: a condition needs a categorical parameter \(a choice\); `x` is"),
        ({"mode": ["d"]}, r"the condition on `mode` names \['d'\]; `mode` takes \['a', 'b'"),
        ({"mode": []}, r"the condition on `mode` names no values"),
        ([], r"`z`: `when` maps parameters to the values that make it active"),
    ],
)
def test_a_bad_condition_is_refused_naming_the_parameter(when, message):
    space = {**CONDITIONAL, "z": {"type": "float", "lower": 0.0, "upper": 1.0, "when": when}}
    with pytest.raises(SearchSpaceError, match=message):
        to_configspace(space, seed=0)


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


def _regret(opt, problem) -> float:
    """The benchmark's rule: the best observed full-budget trial, its noise-free regret."""
    return problem.true(opt.incumbent()[0].config) - problem.optimum


def test_dehb_beats_random_search_at_the_same_budget_on_hartmann6():
    """Ten seeds, 30 brackets (80 full budgets) against 80 random full-budget trials.

    Measured: DEHB median regret 0.36, random search 1.39, and a DEHB whose mutation returns a
    uniform vector (no evolution) 1.31, so the margin separates search from sampling.
    """
    problem = PROBLEMS["hartmann6"]
    space = {p[0]: "interval(0.0, 1.0)" for p in problem.params}
    schedule = make_schedule(81, None, 3, 1)
    dehb, rs = [], []
    for seed in range(10):
        for opt, out in (
            (DEHB(to_configspace(space, seed=seed), schedule, seed, max_brackets=30), dehb),
            (RandomSearch(to_configspace(space, seed=seed), schedule, seed, max_trials=80), rs),
        ):
            _run(opt, lambda c, b: problem.value(c, b / 81))
            out.append(_regret(opt, problem))
    assert np.median(dehb) < 0.6 * np.median(rs)


def _opt_with(rng_seed=0, dim=3, **kwargs):
    space = to_configspace({f"x{i}": "interval(0.0, 1.0)" for i in range(dim)}, seed=0)
    opt = DEHB(space, make_schedule(81, None, 3, 1), rng_seed, **kwargs)
    return opt


def test_de_step_is_rand1_with_binomial_crossover():
    parents = np.array([[0.5, 0.5, 0.5], [0.9, 0.1, 0.6], [0.4, 0.3, 0.2]])
    target = np.array([0.05, 0.95, 0.15])
    mutants = [a + 0.2 * (b - c) for a, b, c in itertools.permutations(parents, 3)]
    opt = _opt_with(crossover_prob=1.0)  # every component from the mutant
    for _ in range(20):
        out = opt.variation.trial_vector(target, parents)
        assert any(np.allclose(out, m) for m in mutants)
    opt = _opt_with(crossover_prob=0.0)  # exactly one component forced from the mutant
    for _ in range(20):
        out = opt.variation.trial_vector(target, parents)
        changed = np.flatnonzero(~np.isclose(out, target))
        assert len(changed) == 1
        assert any(np.isclose(out[changed[0]], m[changed[0]]) for m in mutants)


def test_de_step_resamples_components_outside_the_unit_cube():
    parents = np.array([[0.99, 0.99], [1.0, 1.0], [0.0, 0.0]])  # mutant 1.19 everywhere
    opt = _opt_with(dim=2, crossover_prob=1.0)
    outs = np.array([opt.variation.trial_vector(np.zeros(2), parents) for _ in range(200)])
    assert ((outs >= 0) & (outs <= 1)).all()
    assert outs.std() > 0.2  # uniform resamples, not clipping to the bound


def _filled(opt, brackets):
    """Run `brackets` brackets on a smooth function, so every population is full."""
    opt.max_brackets = brackets
    _run(opt, lambda c, b: sum((v - 0.3) ** 2 for v in c.values()) + 1 / b)
    return opt


def test_a_brackets_first_rung_evolves_from_its_own_fidelity():
    opt = _filled(_opt_with(), 6)
    for bracket in opt.brackets:  # s = 2, 1, 0: the first rungs are 0, 1, 2
        rung = bracket.rungs[0]
        target = np.asarray(opt.population[rung][0][0])
        parents = opt._parents(bracket, 0, rung, target)
        own = {v for v, _ in opt.population[rung]}
        others = {v for r, pop in enumerate(opt.population) if r != rung for v, _ in pop} - own
        pool = [tuple(p) for p in parents]
        assert tuple(target) not in pool  # never the target itself
        assert not set(pool) & others  # never another fidelity's members ...
        n_own = min(bracket.sizes[0], len(own)) - 1  # ... but the own best, less the target
        assert sum(p in own for p in pool) == n_own and len(pool) == max(n_own, 3)


def test_a_higher_rung_evolves_from_the_best_of_the_rung_below():
    opt = _filled(_opt_with(), 6)
    bracket = opt.brackets[3]  # s = 2: sizes 9, 3, 1
    target = np.full(3, 0.123)  # a member of no population
    parents = opt._parents(bracket, 1, 1, target)
    best_below = [v for v, _ in sorted(opt.population[0], key=lambda vf: vf[1])[:3]]
    assert [tuple(p) for p in parents] == best_below
    # a pool of one (the top rung, size 1) is filled with fresh random vectors to four
    parents = opt._parents(bracket, 2, 2, target)
    below = {v for v, _ in opt.population[1]}
    assert len(parents) == 4 and sum(tuple(p) in below for p in parents) == 1


def test_the_kind_shares_match_recent_successes():
    kinds = KindShares(n_rungs=3)
    assert kinds.shares(1) == pytest.approx(dict.fromkeys(HIGHER_RUNG_KINDS, 1 / 3))
    for _ in range(10):
        kinds.record(1, "promotion", won=True)
        kinds.record(1, "mutation_redrawn", won=False)  # counts for `mutation`
    rates = {"promotion": 11 / 12, "mutation": 1 / 12, "mutation_same_rung": 1 / 2}
    expected = {kind: r / sum(rates.values()) for kind, r in rates.items()}
    assert kinds.shares(1) == pytest.approx(expected)
    assert kinds.shares(2) == pytest.approx(dict.fromkeys(HIGHER_RUNG_KINDS, 1 / 3))  # per rung
    for _ in range(10):  # only the last SUCCESS_WINDOW count
        kinds.record(1, "mutation", won=True)
    assert kinds.shares(1)["mutation"] == pytest.approx(kinds.shares(1)["promotion"])


def test_a_dehb_tell_into_a_full_slot_records_whether_its_kind_won():
    opt = _filled(_opt_with(), 3)
    higher = [t for t in opt.trials.values() if t.rung > 0]
    recorded = sum(len(wins) for rung in opt.kinds.wins for wins in rung.values())
    assert higher and 0 < recorded <= len(higher)  # only trials into a full slot count


def test_a_trial_counts_for_the_kind_it_was():
    assert kind_of("promotion") == "promotion"
    assert kind_of("mutation_same_rung_redrawn") == "mutation_same_rung"
    assert kind_of("mutation_redrawn") == kind_of("random_fallback") == "mutation"


def _later_kind_rates(fn, seed):
    """Shares of promotions and own-rung mutations among higher-rung trials after round 1."""
    opt = _opt_with(seed, max_brackets=30)
    _run(opt, lambda c, b: fn(np.array([c["x0"], c["x1"], c["x2"]]), b))
    later = [
        t
        for t in opt.trials.values()
        if t.bracket >= 3 and t.rung != opt.brackets[t.bracket].rungs[0]
    ]
    promoted = np.mean([t.origin == "promotion" for t in later])
    same_rung = np.mean([kind_of(t.origin) == "mutation_same_rung" for t in later])
    return promoted, same_rung


def test_higher_rungs_follow_the_low_fidelities_only_where_they_agree():
    """Where the low fidelities point elsewhere, promotions fade and own-rung evolution grows.

    Measured over seeds 0-19 (20-39): promotions 0.43 (0.43) where the fidelities agree, 0.33
    (0.35) where they mislead; own-rung mutations 0.31 (0.29) and 0.37 (0.38).
    """

    def agree(x, budget):
        return float(np.sum((x - 0.3) ** 2))

    def mislead(x, budget):
        return float(np.sum((x - (0.3 if budget == 81 else 0.8)) ** 2))

    agreeing = np.mean([_later_kind_rates(agree, s) for s in range(20)], axis=0)
    misleading = np.mean([_later_kind_rates(mislead, s) for s in range(20)], axis=0)
    assert agreeing[0] > misleading[0] + 0.05
    assert misleading[1] > agreeing[1] + 0.03


def test_an_own_rung_mutation_draws_its_parents_from_its_own_rung():
    opt = _filled(_opt_with(), 6)
    bracket = opt.brackets[3]  # s = 2: sizes 9, 3, 1
    target = np.array(opt.population[1][0][0])
    parents = {tuple(p) for p in opt._parents(bracket, 1, 1, target, same_rung=True)}
    own = {v for v, _ in opt.population[1]}  # 3 members
    everyone = {v for pop in opt.population for v, _ in pop}
    assert tuple(target) not in parents and len(parents) == 3
    assert own - {tuple(target)} < parents  # the other two members and a fresh random vector
    assert not (parents - own) & everyone


def test_no_configuration_is_asked_twice_at_one_budget():
    """Exact (configuration, budget) pairs are never repeated, promotions included."""
    opt = DEHB(_space(), make_schedule(900, None, 3, 1), 0, max_brackets=30)
    _run(opt, _branin)
    pairs = [(t.budget, tuple(sorted(t.config.items()))) for t in opt.trials.values()]
    assert len(pairs) == len(set(pairs))


def test_a_duplicate_mutant_is_redrawn_and_says_so():
    space = to_configspace({"a": "choice(1, 2, 3, 4, 5, 6, 7, 8)", "b": "choice(x, y, z)"}, seed=0)
    opt = DEHB(space, make_schedule(27, None, 3, 1), 0, max_brackets=4)  # 18 asks at rung 0
    _run(opt, lambda c, b: float(c["a"]) + (c["b"] == "y") + 1 / b)
    rung0 = [t for t in opt.trials.values() if t.rung == 0]
    assert len({tuple(sorted(t.config.items())) for t in rung0}) == len(rung0) == 18
    origins = {t.origin for t in opt.trials.values()}
    assert "mutation_redrawn" in origins or "random_fallback" in origins
    assert "exhausted" not in origins  # 24 configurations: room for every ask


def test_a_space_with_nothing_free_is_refused_before_any_job():
    conf = typed_conf(
        "dehb", OmegaConf.create({"fidelity": {"max": 27}, "limits": {"brackets": 1}})
    )
    with pytest.raises(SearchSpaceError, match=r"every parameter of the search space has one"):
        plan("dehb", replace(conf, params={"a": "choice(1)", "b": "choice(x)"}), [])
    plan("dehb", replace(conf, params={"a": "choice(1)", "b": "choice(x, y)"}), [])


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
    # the documented derivation, computed here: sha256 of "<sweep seed>|<canonical JSON>"
    canonical = json.dumps({"batch": 64.0, "lr": 0.001}, sort_keys=True)
    digest = hashlib.sha256(f"0|{canonical}".encode()).digest()
    assert a == int.from_bytes(digest[:8], "little") % 2**32


def test_random_weights_are_per_configuration():
    spec = {"env.reward.weights.distance": [0.0, 10.0], "env.reward.weights.legs": [0.0, 1.0]}
    w1 = draw_random_weights(spec, {"lr": 0.1}, 0)
    assert w1 == draw_random_weights(spec, {"lr": 0.1}, 0)
    assert w1 != draw_random_weights(spec, {"lr": 0.2}, 0)
    assert set(w1) == set(spec)
    assert 0 <= w1["env.reward.weights.legs"] <= 1 and 0 <= w1["env.reward.weights.distance"] <= 10


def test_override_values_are_hydra_grammar():
    assert format_value(0.1) == "0.1" and format_value(64) == "64" and format_value(True) == "true"
    assert format_value("auto") == "auto" and format_value("a b") == "'a b'"


# ---- the sweep dir's lock --------------------------------------------------------------------


def test_a_held_sweep_lock_refuses_a_second_holder_naming_the_first(tmp_path):
    with sweep_lock(tmp_path):
        holder = (tmp_path / ".lock").read_text()
        assert f"pid {os.getpid()}" in holder
        with pytest.raises(
            SweepLockedError, match=rf"in use by another driver \(pid {os.getpid()}"
        ):
            with sweep_lock(tmp_path):
                pass
    with sweep_lock(tmp_path):  # released: the next driver takes it
        pass


def test_a_deleted_lock_file_stops_a_driver_whose_folder_cannot_be_locked(tmp_path):
    # where the folder cannot be flock'ed (NFS), the lock file alone keeps a second driver
    # out: deleting it under a live driver must stop that driver's next write
    with sweep_lock(tmp_path, lock_folder=False) as held:
        held.verify()  # intact: nothing to say
        (tmp_path / ".lock").unlink()
        with pytest.raises(LockLostError, match=r"\.lock was deleted or replaced"):
            held.verify()
        (tmp_path / ".lock").write_text("a second driver\n")  # a new file, a new inode
        with pytest.raises(LockLostError):
            held.verify()
    with sweep_lock(tmp_path) as held:  # the folder locked: a deleted file lets nobody in
        (tmp_path / ".lock").unlink()
        held.verify()
        with pytest.raises(SweepLockedError, match="one whose lock file was deleted"):
            with sweep_lock(tmp_path):
                pass


def test_atomic_writes_honour_the_umask(tmp_path):
    previous = os.umask(0o022)
    try:
        write_atomic(tmp_path / "shared.yaml", "a: 1\n")
        os.umask(0o077)
        write_atomic(tmp_path / "private.yaml", "a: 1\n")
    finally:
        os.umask(previous)
    assert (tmp_path / "shared.yaml").stat().st_mode & 0o777 == 0o644  # a colleague can read
    assert (tmp_path / "private.yaml").stat().st_mode & 0o777 == 0o600


# ---- the typed journal -----------------------------------------------------------------------


def test_every_event_kind_survives_its_journal_line():
    from hydra_plugins.hpo_rs_sweeper._backends import Outcome
    from hydra_plugins.hpo_rs_sweeper._events import (
        KINDS,
        Ask,
        Cancel,
        Header,
        Intent,
        Reserve,
        Result,
        Stop,
        Submit,
        Tell,
        from_json,
    )
    from hydra_plugins.hpo_rs_sweeper._trials import Trial

    trial = Trial(3, 1, 0, 10, (0.25, 0.5), {"x": 1.5, "c": "a"}, "mutation", target=2)
    events = [
        Header({"seeds": [1, 2], "space": {"x": "interval(0, 1)"}}, 1.0),
        Ask(trial, ("x=1.5", "budget=10"), (1, (1, 2)), 30, 2.0),
        Intent(7, ("x=1.5", "seed=1"), 3.0),
        Submit(3, 1, "123", 7, 1, 4.0),
        Result(3, 1, Outcome(False, (), "ValueError: no", "3/7", False), ("a", "b"), 5.0),
        Result(3, 0, Outcome(True, (0.5, 0.75), None, None), (), 5.5),
        Reserve(3, 10, 6.0, 1, "RuntimeError: killed"),
        Tell(3, "infeasible", None, math.inf, (0.5,), ("a",), 7.0),
        Cancel(3, 8.0),
        Stop(9.5, 10.0, "SIGTERM"),
    ]
    assert {type(e) for e in events} == set(KINDS.values())  # every kind, so a new one is tested
    for event in events:
        line = json.dumps(event.to_json(), allow_nan=True)
        assert from_json(json.loads(line)) == event


def test_a_whole_line_that_is_no_event_is_an_error_naming_it(tmp_path):
    from hydra_plugins.hpo_rs_sweeper._events import Journal, JournalError

    path = tmp_path / "sweeper_events.jsonl"
    path.write_text('{"type": "cancel", "trial_id": 1, "time": 2.0}\n{"type": "ask"}\n')
    with pytest.raises(JournalError, match="line 2: not a sweeper event"):
        Journal(path).read()


def test_the_journal_header_is_read_from_the_first_line_alone(tmp_path):
    from hydra_plugins.hpo_rs_sweeper._events import Header, Journal

    path = tmp_path / "sweeper_events.jsonl"
    assert Journal(path).header() is None  # no journal yet
    header = {"type": "header", "sweep": {"warm_start_sources": ["a"]}, "time": 1.0}
    path.write_text(json.dumps(header) + "\n" + '{"type": "cancel", "trial_id": 1, "time": 2.0}\n')
    assert Journal(path).header() == Header(sweep={"warm_start_sources": ["a"]}, time=1.0)
    path.write_text(json.dumps(header)[:-3])  # torn by a crash before the line ended
    assert Journal(path).header() is None
    path.write_text('{"type": "cancel", "trial_id": 1, "time": 2.0}\n')  # no header first
    assert Journal(path).header() is None


def test_the_first_round_samples_every_rungs_first_population_uniformly():
    """As the reference's random initial populations: in brackets 0..s_max a bracket's first
    rung is uniform samples, so the full budget's population does not start from promotions
    alone; afterwards those rungs evolve."""
    opt = _opt_with(0, max_brackets=9)
    _run(opt, lambda c, b: float(c["x0"] + c["x1"]))
    s_max = opt.schedule.s_max
    first_rung = [t for t in opt.trials.values() if t.rung == opt.brackets[t.bracket].rungs[0]]
    assert {t.origin for t in first_rung if t.bracket <= s_max} == {"random"}
    assert {t.rung for t in first_rung if t.bracket <= s_max} == set(range(s_max + 1))
    assert "mutation" in {t.origin for t in first_rung if t.bracket > s_max}


def test_the_printed_resume_command_survives_a_folder_with_a_space_and_a_quote(monkeypatch):
    import shlex

    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra_plugins.hpo_rs_sweeper._run import resume_command

    folder = Path("/tmp/my sweeps/it's here")
    monkeypatch.setattr(sys, "argv", ["app.py", "-m", "x=1", "hydra.sweep.dir=/old"])
    words = shlex.split(resume_command(folder))  # as the shell splits it
    assert words[2:4] == ["-m", "x=1"] and "hydra.sweep.dir=/old" not in words
    (override,) = OverridesParser.create().parse_overrides(
        [w for w in words if w.startswith("hydra.sweep.dir=")]
    )
    assert override.value() == str(folder)  # as Hydra reads it
