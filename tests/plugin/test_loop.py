"""The sweep loop in-process: failure policy at every position, limits, direction, replay.

Jobs run through `FunctionBackend` (helpers_backend.py), an in-process backend with a
scripted, seeded completion order: real submitit cannot fix the order in which concurrent
jobs finish, and these tests need it. The real backends run in test_sweeps.py.
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass, replace

import pytest
from helpers_backend import FunctionBackend, make_conf
from hydra_plugins.hpo_rs_sweeper._backends import Outcome, outcome_from_return
from hydra_plugins.hpo_rs_sweeper._events import JournalError
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._loop import DriverStopped, SweepAborted, SweepLoop
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._plan import plan
from hydra_plugins.hpo_rs_sweeper._random_search import RandomSearch
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError, to_configspace
from hydra_plugins.hpo_rs_sweeper._state import ResumeMismatch
from hydra_plugins.hpo_rs_sweeper.config import SweeperConf, typed_conf
from omegaconf import OmegaConf


def _value(p):
    return (p["x"] - 1.0) ** 2 + (p["y"] - 2.0) ** 2 + 10.0 / p["budget"] + 0.01 * p["seed"]


def ok(p, job):
    return Outcome(True, values=(_value(p),))


def _loop(
    tmp_path, fn=ok, brackets=3, order_seed=0, backend_options=None, clock=time.time, **settings
):
    space = to_configspace({"x": "interval(-5.0, 5.0)", "y": "interval(-5.0, 5.0)"}, seed=0)
    schedule = make_schedule(90, None, 3, 1)
    opt = DEHB(space, schedule, 0, max_brackets=brackets)
    backend = FunctionBackend(fn, order_seed=order_seed, **(backend_options or {}))
    total = settings.pop("planned_env_steps", None)
    loop = SweepLoop(
        opt,
        backend,
        make_conf(**settings),
        tmp_path,
        lambda o: None,
        total_env_steps=total,
        clock=clock,
    )
    return loop, backend


def _trials(tmp_path):
    return [json.loads(line) for line in (tmp_path / "trials.jsonl").read_text().splitlines()]


def test_a_sweep_completes_with_correct_accounting(tmp_path):
    loop, backend = _loop(tmp_path)
    loop.run()
    trials = _trials(tmp_path)
    assert len(trials) == 13 + 4 + 3
    assert sum(t["cost"] for t in trials) == 2 * (9 * 10 + 3 * 30 + 90 + 3 * 30 + 90 + 3 * 90)
    assert all(
        len(t["seed_values"]) == 2 and t["value"] == pytest.approx(sum(t["seed_values"]) / 2)
        for t in trials
    )
    assert len(backend.submitted) == 2 * 20 and backend.max_in_flight <= 3
    best = OmegaConf.load(tmp_path / "optimization_results.yaml")
    assert best.budget == 90 and best.best_value == min(
        t["value"] for t in trials if t["budget"] == 90
    )
    incumbents = [json.loads(x) for x in (tmp_path / "incumbent.jsonl").read_text().splitlines()]
    assert [i["value"] for i in incumbents] == sorted(
        (i["value"] for i in incumbents), reverse=True
    )
    assert incumbents[-1]["cumulative_cost"] <= sum(t["cost"] for t in trials)


def _any_fidelity_wins(p, job):
    # the low budgets look best, so the two incumbent rules pick different trials
    return Outcome(True, values=(_value(p) - 100.0 / p["budget"],))


@pytest.mark.parametrize("rule", ["full_budget", "any_fidelity"])
def test_the_incumbent_rule_picks_the_incumbent_and_both_are_written(tmp_path, rule):
    loop, _ = _loop(tmp_path, _any_fidelity_wins, incumbent=rule)
    loop.run()
    trials = _trials(tmp_path)
    best_full = min((t for t in trials if t["budget"] == 90), key=lambda t: t["value"])
    best_any = min(trials, key=lambda t: t["value"])
    assert best_any["budget"] < 90  # the two rules differ on this task
    results = OmegaConf.load(tmp_path / "optimization_results.yaml")
    expected = best_full if rule == "full_budget" else best_any
    assert results.incumbent_rule == rule
    assert (results.trial_id, results.best_value) == (expected["trial_id"], expected["value"])
    assert results.full_budget_best.trial_id == best_full["trial_id"]
    assert results.any_fidelity_best.trial_id == best_any["trial_id"]
    assert results.any_fidelity_best.budget == best_any["budget"]


@pytest.mark.parametrize("position", list(range(0, 13)))
def test_a_permanent_failure_anywhere_in_a_bracket_never_hangs(tmp_path, position):
    # Jobs 2*position and 2*position+1 are the two seeds of the position-th trial asked; every
    # retry of theirs fails too. Position 8 is the last job of rung 0, 11 the last of rung 1.
    failing: set[int] = set()

    def fn(p, job):
        key = (p["x"], p["y"], p["budget"])
        if job in (2 * position, 2 * position + 1) or key in failing:
            failing.add(key)
            return Outcome(False, error="boom")
        return ok(p, job)

    loop, _ = _loop(tmp_path, fn, brackets=1, max_failure_rate=1.0)
    loop.run()
    trials = _trials(tmp_path)
    assert len(trials) == 13
    failed = [t for t in trials if t["status"] == "failed"]
    assert len(failed) >= 1 and all(t["retries"] >= 1 for t in failed)
    assert all(t["errors"] for t in failed)
    assert_failures_told_the_worst_seen(trials)


def assert_failures_told_the_worst_seen(trials, sign=1.0):
    """Replayed in tell order: each failure's value is the worst ok value told before it."""
    worst = None
    for t in trials:
        if t["status"] == "ok":
            worst = t["value"] if worst is None else (max if sign > 0 else min)(worst, t["value"])
        else:
            assert t["value"] == worst
            assert t["fitness"] == (None if worst is None else sign * worst)  # strict JSON


def test_a_transient_failure_is_retried_and_succeeds(tmp_path):
    loop, backend = _loop(
        tmp_path,
        lambda p, job: Outcome(False, error="flaky") if job == 3 else ok(p, job),
        brackets=1,
    )
    loop.run()
    trials = _trials(tmp_path)
    assert all(t["status"] == "ok" for t in trials)
    retried = [t for t in trials if t["retries"] == 1]
    assert len(retried) == 1 and retried[0]["errors"] == ["flaky"]
    assert len(backend.submitted) == 2 * 13 + 1


def test_abort_past_the_failure_rate_names_the_failures(tmp_path):
    loop, backend = _loop(
        tmp_path,
        lambda p, job: Outcome(False, error=f"bad job {job}") if p["x"] > 0 else ok(p, job),
        max_failure_rate=0.1,
        max_retries=0,
    )
    with pytest.raises(RuntimeError, match=r"sweep aborted: \d+ of \d+ trials failed.*bad job"):
        loop.run()
    assert not backend.running  # in-flight work was cancelled
    assert (tmp_path / "trials.jsonl").is_file()


def test_infeasible_configurations_are_recorded_once_and_never_abort(tmp_path):
    # A task that refuses half the space itself (retryable=False): no retries, status
    # "infeasible", the failure value as fitness, and no abort though far above the rate.
    def fn(p, job):
        if p["x"] > 0:
            return Outcome(False, error="InfeasibleConfig: x > 0", retryable=False)
        return ok(p, job)

    loop, backend = _loop(tmp_path, fn, brackets=1, max_failure_rate=0.1, max_retries=2)
    loop.run()
    trials = _trials(tmp_path)
    infeasible = [t for t in trials if t["status"] == "infeasible"]
    assert len(trials) == 13 and infeasible
    assert all(t["retries"] == 0 and "x > 0" in t["errors"][0] for t in infeasible)
    assert len(backend.submitted) == 2 * 13  # nothing resubmitted
    assert_failures_told_the_worst_seen(trials)


@pytest.mark.parametrize("order_seed", [0, 1, 2])
def test_env_step_limit_never_overshoots_with_several_workers(tmp_path, order_seed):
    loop, backend = _loop(
        tmp_path, brackets=None, order_seed=order_seed, max_env_steps=1000, n_workers=4
    )
    loop.run()
    trials = _trials(tmp_path)
    spent = sum(t["cost"] for t in trials)
    assert spent <= 1000 and spent >= 1000 - 2 * 90  # stops only when the next trial would not fit
    assert sum(int(o[-2].split("=")[1]) for o, _ in backend.submitted) == spent  # budget per job


def _events(tmp_path):
    return [json.loads(x) for x in (tmp_path / "sweeper_events.jsonl").read_text().splitlines()]


def test_trial_limit_with_cancel_cancels_in_flight_work(tmp_path):
    loop, backend = _loop(tmp_path, brackets=None, max_trials=7, on_exhaustion="cancel")
    loop.run()
    cancels = [e for e in _events(tmp_path) if e["type"] == "cancel"]
    assert backend.cancelled and cancels  # in-flight jobs were cancelled, and journaled
    assert len(_trials(tmp_path)) == 7 - len(cancels) < 7
    asks = [e for e in _events(tmp_path) if e["type"] == "ask"]
    assert len(asks) == 7  # nothing asked after the limit


def test_resume_after_a_cancel_leaves_the_cancelled_trials_out(tmp_path):
    first, _ = _loop(tmp_path, brackets=None, max_trials=7, on_exhaustion="cancel")
    first.run()
    resumed, backend = _loop(tmp_path, brackets=None, max_trials=7, on_exhaustion="cancel")
    resumed.replay()
    assert not resumed.state.pending  # cancelled trials are not resubmitted
    resumed.run()
    assert backend.submitted == [] and resumed.state.trials == first.state.trials


def test_maximisation_is_negated_only_inside(tmp_path):
    loop, _ = _loop(
        tmp_path,
        lambda p, job: Outcome(True, values=(-_value(p),)),
        brackets=2,
        direction="maximize",
    )
    loop.run()
    trials = _trials(tmp_path)
    assert all(t["fitness"] == pytest.approx(-t["value"]) for t in trials)
    best = OmegaConf.load(tmp_path / "optimization_results.yaml")
    assert best.best_value == max(t["value"] for t in trials if t["budget"] == 90)
    assert best.direction == "maximize"


def _job_return(value=None, error=None):
    from hydra.core.utils import JobReturn, JobStatus

    job = JobReturn()
    job.status = JobStatus.FAILED if error is not None else JobStatus.COMPLETED
    job._return_value = error if error is not None else value
    return job


class _Infeasible(ValueError):
    retryable = False


@pytest.mark.parametrize(
    ("value", "n_values", "message"),
    [
        (float("nan"), 1, "non-finite"),
        (float("inf"), 1, "non-finite"),
        ([1.0, float("-inf")], 2, "non-finite"),
        ([1.0], 2, "expected 2 value(s)"),
        ("abc", 1, "non-number"),
        ([None], 1, "non-number"),
    ],
)
def test_a_bad_task_return_becomes_a_retryable_failure(value, n_values, message):
    outcome = outcome_from_return(_job_return(value), n_values)
    assert not outcome.ok and message in outcome.error and outcome.retryable


@pytest.mark.parametrize(
    "value",
    [
        {"env_steps": 5},
        {"values": 1.0, "env_steps": -1},
        {"values": 1.0, "env_steps": 2.5},
        {"values": 1.0, "cost": 3},
    ],
)
def test_a_bad_mapping_return_names_what_a_mapping_needs(value):
    outcome = outcome_from_return(_job_return(value), 1)
    assert not outcome.ok and "a mapping needs `values`" in outcome.error


def test_a_task_may_report_the_env_steps_it_trained():
    both = outcome_from_return(_job_return({"values": [1.0, 2.0], "env_steps": 17}), 2)
    assert both == Outcome(True, (1.0, 2.0), env_steps=17)
    assert outcome_from_return(_job_return({"values": 4}), 1) == Outcome(True, (4.0,))


def test_trained_steps_are_the_cost_and_the_limit_counts_them(tmp_path):
    """A trainer that trains less than the budget (whole units) leaves the rest to others."""

    def short(p, job):  # 10 % under each budget
        return Outcome(True, values=(_value(p),), env_steps=int(p["budget"] * 0.9))

    nominal, _ = _loop(tmp_path / "nominal", brackets=None, max_env_steps=1000, n_workers=1)
    nominal.run()
    loop, _ = _loop(tmp_path / "short", short, brackets=None, max_env_steps=1000, n_workers=1)
    loop.run()
    trials = _trials(tmp_path / "short")
    assert all(t["cost"] == 2 * int(t["budget"] * 0.9) for t in trials)
    spent = sum(t["cost"] for t in trials)
    assert spent <= 1000 and len(trials) > len(_trials(tmp_path / "nominal"))
    # the journal holds the steps: a resume rebuilds the same accounting
    resumed, backend = _loop(tmp_path / "short", short, brackets=None, max_env_steps=1000)
    resumed.replay()
    assert resumed.state.reserved_steps == loop.state.reserved_steps == spent
    resumed.run()
    assert backend.submitted == []


def test_task_returns_and_exceptions_become_outcomes():
    assert outcome_from_return(_job_return([1.5, 2]), 2) == Outcome(True, (1.5, 2.0))
    assert outcome_from_return(_job_return(3), 1).values == (3.0,)
    failed = outcome_from_return(_job_return(error=RuntimeError("boom")), 1)
    assert (failed.ok, failed.error, failed.retryable) == (False, "RuntimeError: boom", True)
    infeasible = outcome_from_return(_job_return(error=_Infeasible("never runs")), 1)
    assert not infeasible.ok and not infeasible.retryable


def test_nan_results_through_hydra_are_failed_trials(tmp_path):
    values = {}

    def fn(p, job):  # jobs 0 and 1 (the first trial's two seeds) return NaN through Hydra
        value = float("nan") if job in (0, 1) else _value(p)
        values[job] = value
        return outcome_from_return(_job_return(value), 1)

    loop, _ = _loop(tmp_path, fn, brackets=1, max_retries=0, max_failure_rate=1.0)
    loop.run()
    trials = _trials(tmp_path)
    failed = [t for t in trials if t["status"] == "failed"]
    assert [t["trial_id"] for t in failed] == [0] and "non-finite" in failed[0]["errors"][0]
    assert_failures_told_the_worst_seen(trials)


def test_random_weights_are_the_same_for_every_job_of_one_configuration(tmp_path):
    """combined_rs: weights drawn per configuration, identical across its seeds and rungs."""
    spec = {"w.a": [0.0, 1.0], "w.b": [2.0, 5.0]}
    loop, backend = _loop(tmp_path, brackets=3, random_weights=spec)
    loop.run()
    weights_by_config: dict[tuple, set] = {}
    for overrides, _ in backend.submitted:
        items = dict(o.split("=", 1) for o in overrides)
        config = (items["x"], items["y"])
        weights_by_config.setdefault(config, set()).add((items["w.a"], items["w.b"]))
    assert any(len(o) > 2 for o, _ in backend.submitted)
    assert all(len(w) == 1 for w in weights_by_config.values())  # one draw per configuration
    promoted = [c for c, t in _configs_by_rungs(tmp_path).items() if len(t) > 1]
    assert promoted and all(c in weights_by_config for c in promoted)
    draws = [next(iter(w)) for w in weights_by_config.values()]
    assert len(set(draws)) == len(draws)  # different configurations, different weights
    assert all(0 <= float(a) <= 1 and 2 <= float(b) <= 5 for a, b in draws)


def _configs_by_rungs(tmp_path):
    out: dict[tuple, set] = {}
    for t in _trials(tmp_path):
        key = tuple(repr(t["config"][k]) for k in ("x", "y"))
        out.setdefault(key, set()).add(t["rung"])
    return out


def test_replay_rebuilds_the_exact_state(tmp_path):
    first, _ = _loop(tmp_path / "a", brackets=2)
    first.run()
    replayed, _ = _loop(tmp_path / "a", brackets=2)
    replayed.replay()
    assert replayed.opt.population == first.opt.population
    assert [t.vector for t in replayed.opt.trials.values()] == [
        t.vector for t in first.opt.trials.values()
    ]
    assert replayed.state.trials == first.state.trials and not replayed.state.pending


def test_replay_refuses_a_changed_configuration(tmp_path):
    first, _ = _loop(tmp_path, brackets=1)
    first.run()
    space = to_configspace({"x": "interval(-4.0, 5.0)", "y": "interval(-5.0, 5.0)"}, seed=0)
    schedule = make_schedule(90, None, 3, 1)
    other = SweepLoop(
        DEHB(space, schedule, 0, max_brackets=1),
        FunctionBackend(ok),
        make_conf(),
        tmp_path,
        lambda o: None,
    )
    with pytest.raises(ResumeMismatch, match="resume mismatch at trial 0") as refused:
        other.replay()
    assert str(refused.value).endswith(
        "; the sweep configuration or code changed since the journal was written"
    )


@pytest.mark.parametrize("crash_after", [3, 10, 18])
def test_crash_with_out_of_order_completions_then_resume_is_exact(tmp_path, crash_after):
    options = {"order_by_content": True, "max_per_poll": 2}
    reference, _ = _loop(tmp_path / "ref", brackets=3, backend_options=options)
    reference.run()
    crashed, _ = _loop(
        tmp_path / "s", brackets=3, backend_options={**options, "crash_after_polls": crash_after}
    )
    with pytest.raises(KeyboardInterrupt):
        crashed.run()
    assert len(crashed.state.trials) < len(reference.state.trials)
    resumed, _ = _loop(tmp_path / "s", brackets=3, backend_options=options)
    resumed.replay()
    resumed.run()
    key = lambda t: (t["trial_id"], t["config"], t["budget"], t["seed_values"], t["status"])  # noqa: E731
    assert [key(t) for t in _trials(tmp_path / "s")] == [key(t) for t in _trials(tmp_path / "ref")]
    assert resumed.state.incumbents[-1].trial_id == reference.state.incumbents[-1].trial_id


@pytest.mark.parametrize(
    "tail",
    [b'{"type": "result", "trial_id": 3, "ru', b"\x00" * 40, b'{"type": "tell"}garbage\n'],
    ids=["cut-short", "nul-filled", "undecodable"],
)
def test_a_torn_journal_tail_resumes_through_two_more_crashes(tmp_path, tail):
    options = {"order_by_content": True, "max_per_poll": 2}
    reference, _ = _loop(tmp_path / "ref", brackets=3, backend_options=options)
    reference.run()
    events = tmp_path / "s" / "sweeper_events.jsonl"
    for crash_after in (4, 5, 5):  # crash, tear the tail, resume: three times over
        crashed, _ = _loop(
            tmp_path / "s",
            brackets=3,
            backend_options={**options, "crash_after_polls": crash_after},
        )
        if events.exists():
            crashed.replay()
        with pytest.raises(KeyboardInterrupt):
            crashed.run()
        with events.open("ab") as handle:
            handle.write(tail)
    resumed, _ = _loop(tmp_path / "s", brackets=3, backend_options=options)
    resumed.replay()
    resumed.run()
    key = lambda t: (t["trial_id"], t["config"], t["budget"], t["seed_values"], t["status"])  # noqa: E731
    assert [key(t) for t in _trials(tmp_path / "s")] == [key(t) for t in _trials(tmp_path / "ref")]
    assert all(json.loads(line) for line in events.read_text().splitlines())  # no tear left


def test_a_damaged_line_inside_the_journal_is_an_error_naming_it(tmp_path):
    loop, _ = _loop(tmp_path, brackets=1)
    loop.run()
    events = tmp_path / "sweeper_events.jsonl"
    lines = events.read_text().splitlines(keepends=True)
    lines[4] = "{not json\n"
    events.write_text("".join(lines))
    fresh, _ = _loop(tmp_path, brackets=1)
    with pytest.raises(JournalError, match=rf"{events} line 5 is damaged"):
        fresh.replay()


class _CrashAfterLaunch(FunctionBackend):
    """Launches the `n`-th job, then the driver dies before it can journal the submit."""

    def __init__(self, fn, n):
        super().__init__(fn, order_seed=0)
        self.n = n

    def submit(self, overrides, job_num):
        job_id = super().submit(overrides, job_num)
        if len(self.submitted) == self.n:
            raise KeyboardInterrupt("killed between launch and journal")
        return job_id


def test_a_crash_between_launch_and_journal_never_reuses_a_job_number(tmp_path):
    space = to_configspace({"x": "interval(-5.0, 5.0)", "y": "interval(-5.0, 5.0)"}, seed=0)
    schedule = make_schedule(90, None, 3, 1)
    first = _CrashAfterLaunch(ok, n=5)
    loop = SweepLoop(
        DEHB(space, schedule, 0, max_brackets=1),
        first,
        make_conf(),
        tmp_path,
        lambda o: None,
    )
    with pytest.raises(KeyboardInterrupt):
        loop.run()
    resumed, backend = _loop(tmp_path, brackets=1)
    resumed.replay()
    resumed.run()
    launched_before = {num for _, num in first.submitted}
    assert not launched_before & {num for _, num in backend.submitted}
    assert len(_trials(tmp_path)) == 13


def test_one_job_for_all_seeds(tmp_path):
    def fn(p, job):
        return Outcome(True, values=(_value({**p, "seed": 1}), _value({**p, "seed": 2})))

    backend_loop, backend = _loop(tmp_path, fn, brackets=1, seed_mode="all")
    backend_loop.run()
    trials = _trials(tmp_path)
    assert len(backend.submitted) == 13  # one job per configuration
    assert all(o[-1] == "seed=[1,2]" for o, _ in backend.submitted)
    assert all(len(t["seed_values"]) == 2 and t["cost"] == 2 * t["budget"] for t in trials)


def test_each_finished_trial_prints_one_readable_progress_line(tmp_path, caplog):
    caplog.set_level("INFO", logger="hydra_plugins.hpo_rs_sweeper._loop")
    loop, _ = _loop(tmp_path, brackets=1, planned_env_steps=2 * (9 * 10 + 3 * 30 + 90))
    loop.run()
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("[sweep]")]
    assert len(lines) == 13  # one per finished trial
    pattern = (
        r"\[sweep\] trial \d+ \(b0 r\d, [\d,]+\) ok [\d.e+-]+ \| best .+ \| \d+ done, \d+ in "
        r"flight, \d+ failed \| [\d,]+ steps, \d+% of plan, ETA \d+:\d\d"
    )
    assert all(re.fullmatch(pattern, line) for line in lines), lines[0]
    assert "(t" in lines[-1] and ", full)" in lines[-1] and ", any)" in lines[-1]
    assert lines[-1].endswith("100% of plan, ETA 0:00")


def test_a_numeric_failure_value_is_told_for_every_failure(tmp_path):
    loop, _ = _loop(
        tmp_path,
        lambda p, job: Outcome(False, error="boom") if job < 2 else ok(p, job),
        brackets=1,
        failed_value="7.5",
        max_retries=0,
        max_failure_rate=1.0,
    )
    loop.run()
    failed = [t for t in _trials(tmp_path) if t["status"] == "failed"]
    assert [t["trial_id"] for t in failed] == [0]
    assert failed[0]["value"] == 7.5 and failed[0]["fitness"] == 7.5


def test_the_wall_time_limit_stops_new_trials_and_drains(tmp_path):
    def slow(p, job):
        time.sleep(0.02)
        return ok(p, job)

    loop, backend = _loop(tmp_path, slow, brackets=None, max_wall_s=0.3, n_workers=1)
    loop.run()  # no bracket limit: only the wall time ends it
    trials = _trials(tmp_path)
    assert 1 <= len(trials) < 13  # it stopped asking before one bracket was done
    assert all(t["status"] == "ok" for t in trials) and not backend.running  # drained


@pytest.mark.parametrize(("limit", "started"), [(49.999, 4), (50.0, 5), (50.001, 5)])
def test_the_wall_time_look_ahead_starts_a_trial_only_if_it_should_end_in_time(
    tmp_path, limit, started
):
    """One worker and seed, a clock the jobs advance one second per env step: the first
    result (budget 10) sets the expectation to 1 s per step, so the budget-10 trial that
    would start at t = 10 k is expected to end at 10 k + 10, and starts only if that is
    within the limit (at it included)."""
    now = [1000.0]  # the sweep starts here

    def timed(p, job):
        now[0] += p["budget"]
        return ok(p, job)

    loop, _ = _loop(
        tmp_path,
        timed,
        brackets=None,
        max_wall_s=limit,
        n_workers=1,
        seeds=[1],
        clock=lambda: now[0],
    )
    loop.run()
    trials = _trials(tmp_path)
    assert len(trials) == started and {t["budget"] for t in trials} == {10}
    assert now[0] == 1000 + 10 * started  # none started that it then had to wait for


def test_finite_seed_values_whose_mean_overflows_are_a_failed_trial(tmp_path):
    """1e308 on both seeds averages to inf: told as a failure, never as an infinite `ok`."""
    loop, _ = _loop(
        tmp_path,
        lambda p, job: Outcome(True, values=(1e308,)) if job < 2 else ok(p, job),
        brackets=1,
        failed_value="7.5",
        max_retries=0,
        max_failure_rate=1.0,
    )
    loop.run()
    trials = _trials(tmp_path)
    first = next(t for t in trials if t["trial_id"] == 0)
    assert first["status"] == "failed" and first["value"] == 7.5
    assert any("not finite" in e for e in first["errors"])
    assert all(t["status"] == "ok" for t in trials if t["trial_id"] != 0)
    for name in ("trials.jsonl", "sweeper_events.jsonl", "incumbent.jsonl"):
        text = (tmp_path / name).read_text()
        assert "Infinity" not in text and "NaN" not in text, name


def _strict(line: str):
    """json.loads that refuses NaN and Infinity, as every standard JSON reader does."""

    def refuse(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(line, parse_constant=refuse)


def _first_trial_fails(p, job):
    return Outcome(False, error="boom") if job in (0, 1) else ok(p, job)


def test_a_failure_with_no_value_to_stand_in_is_strict_json_and_replays_the_same(tmp_path):
    # the first trial fails before any value is seen: told the worst fitness (inf), which
    # every file writes as null; a replay restores inf, so the resumed sweep is the same one
    loop, _ = _loop(tmp_path / "s", _first_trial_fails, brackets=1, max_retries=0)
    loop.run()
    for name in ("sweeper_events.jsonl", "trials.jsonl", "incumbent.jsonl"):
        for line in (tmp_path / "s" / name).read_text().splitlines():
            _strict(line)
    first = _trials(tmp_path / "s")[0]
    assert (first["status"], first["value"], first["fitness"]) == ("failed", None, None)
    replayed, _ = _loop(tmp_path / "s", _first_trial_fails, brackets=1, max_retries=0)
    replayed.replay()
    assert replayed.opt.fitness[first["trial_id"]] == math.inf
    assert [t.fitness for t in replayed.state.trials] == [t.fitness for t in loop.state.trials]


@pytest.mark.parametrize("old_value", ["NaN", "Infinity"])
def test_an_old_journal_with_a_non_finite_tell_resumes_as_a_failed_trial(tmp_path, old_value):
    # before 2026-12, failed_value=nan was journaled as NaN and an overflowing mean as an
    # infinite ok value; every resume then died at that line
    loop, _ = _loop(tmp_path, brackets=1)
    loop.run()
    events = tmp_path / "sweeper_events.jsonl"
    lines = events.read_text().splitlines()
    tells = [i for i, line in enumerate(lines) if json.loads(line)["type"] == "tell"]
    old = json.loads(lines[tells[-1]])
    status = "failed" if old_value == "NaN" else "ok"
    lines[tells[-1]] = json.dumps({**old, "status": status, "value": None, "fitness": 0.0}).replace(
        '"fitness": 0.0', f'"fitness": {old_value}'
    )
    if old_value == "Infinity":
        lines[tells[-1]] = lines[tells[-1]].replace('"value": null', '"value": Infinity')
    events.write_text("\n".join(lines[: tells[-1] + 1]) + "\n")  # the old driver died there
    resumed, _ = _loop(tmp_path, brackets=1)
    resumed.replay()
    resumed.run()
    last = next(t for t in _trials(tmp_path) if t["trial_id"] == old["trial_id"])
    worst = max(t["value"] for t in _trials(tmp_path)[:-1] if t["status"] == "ok")
    assert last["status"] == "failed" and last["value"] == last["fitness"]
    assert math.isfinite(last["fitness"]) and last["value"] >= worst - 1e-12


def test_an_event_of_a_trial_never_asked_is_named_with_its_line(tmp_path):
    loop, _ = _loop(tmp_path, brackets=1)
    loop.run()
    events = tmp_path / "sweeper_events.jsonl"
    lines = events.read_text().splitlines(keepends=True)
    submit = json.loads(next(x for x in lines if json.loads(x)["type"] == "submit"))
    lines.insert(3, json.dumps({**submit, "trial_id": 99}) + "\n")  # a second driver's line
    events.write_text("".join(lines))
    fresh, _ = _loop(tmp_path, brackets=1)
    said = (
        rf"^{events} line 4: a submit event for trial/run 99 that no earlier line asked for; two "
        "drivers wrote this journal at once, or it was edited: restore it from a copy, or start "
        "a new sweep dir$"
    )
    with pytest.raises(JournalError, match=said):
        fresh.replay()


# ---- the limits at, just below and just above their boundaries ------------------------------


def _failing_trials(indices, transient=()):
    """Trials (in ask order: their first job's order) that fail every attempt, or only the
    first attempt (`transient`)."""
    seen: list[tuple] = []
    attempts: dict[tuple, int] = {}

    def fn(p, job):
        key = (p["x"], p["y"], p["budget"])
        if key not in seen:
            seen.append(key)
        index = seen.index(key)
        attempts[key, p["seed"]] = attempts.get((key, p["seed"]), 0) + 1
        if index in indices or (index in transient and attempts[key, p["seed"]] == 1):
            return Outcome(False, error=f"boom {index}")
        return ok(p, job)

    return fn


@pytest.mark.parametrize(
    ("rate", "failing", "transient", "aborted_at"),
    [
        (0.25, {0}, (), None),  # 1 of 4 is the allowed rate itself: goes on
        (0.25, {0, 1}, (), "2 of 4"),  # just above, as soon as min_trials are told
        (0.25, {0}, (1, 2), None),  # retried and then ok: no failures
        (0.0, set(), (), None),  # none allowed, none failed: never aborts
        (0.0, {5}, (), "1 of 6"),  # the first failure past min_trials aborts
        (0.5, {0, 1, 2}, (), "3 of 4"),  # not before min_trials (4) were told
    ],
)
def test_the_failure_rate_at_and_around_its_boundary(
    tmp_path, rate, failing, transient, aborted_at
):
    loop, _ = _loop(
        tmp_path,
        _failing_trials(failing, transient),
        brackets=1,
        order_seed=None,  # results in ask order: the k-th trial told is the k-th asked
        max_failure_rate=rate,
        min_trials_for_abort=4,
        max_retries=1,
    )
    if aborted_at is None:
        loop.run()
        assert len(_trials(tmp_path)) == 13
        assert sum(t["status"] == "failed" for t in _trials(tmp_path)) == len(failing)
    else:
        with pytest.raises(SweepAborted, match=rf"sweep aborted: {aborted_at} trials failed"):
            loop.run()


@pytest.mark.parametrize(("limit", "n_trials"), [(99, 4), (100, 5), (101, 5), (119, 5), (120, 6)])
def test_the_env_step_limit_at_and_around_a_trials_cost(tmp_path, limit, n_trials):
    # a trial at the lowest budget costs 10 steps x 2 seeds = 20
    loop, _ = _loop(tmp_path, brackets=None, max_env_steps=limit, order_seed=None)
    loop.run()
    trials = _trials(tmp_path)
    assert len(trials) == n_trials and sum(t["cost"] for t in trials) <= limit


def test_a_retry_spends_its_budget_again_against_the_env_step_limit(tmp_path):
    # trial 0's first attempts fail once each: 2 x 10 steps more, so 100 steps buy 4 trials
    fn = _failing_trials(set(), transient=(0,))
    loop, _ = _loop(tmp_path, fn, brackets=None, max_env_steps=100, order_seed=None)
    loop.run()
    assert len(_trials(tmp_path)) == 4
    assert loop.state.reserved_steps <= 100


@pytest.mark.parametrize(("limit", "n"), [(4, 4), (5, 5), (13, 13), (14, 14)])
def test_the_trial_limit_is_exact(tmp_path, limit, n):
    loop, _ = _loop(tmp_path, brackets=None, max_trials=limit)
    loop.run()
    assert len(_trials(tmp_path)) == n


def test_a_resume_after_a_stop_restores_the_time_spent_before_it(tmp_path):
    loop, _ = _loop(tmp_path, brackets=1)
    calls = 0

    def stop_after_five(p, job):
        nonlocal calls
        calls += 1
        if calls == 5:
            loop.request_stop("SIGTERM")
        time.sleep(0.01)
        return ok(p, job)

    loop.backend.fn = stop_after_five
    with pytest.raises(DriverStopped):
        loop.run()
    events = [json.loads(x) for x in (tmp_path / "sweeper_events.jsonl").read_text().splitlines()]
    spent = events[-1]["elapsed_s"]
    assert events[-1]["type"] == "stop" and spent > 0.04
    resumed, _ = _loop(tmp_path, brackets=1)
    resumed.replay()
    assert resumed.state.elapsed_before == spent and resumed.state.session_start is None
    before = time.time()
    resumed.run()
    wall = [
        json.loads(x)["wall_s"] for x in (tmp_path / "incumbent.jsonl").read_text().splitlines()
    ]
    assert max(wall) <= spent + (time.time() - before) + 1e-6
    last_stop = json.loads((tmp_path / "sweeper_events.jsonl").read_text().splitlines()[-1])
    assert last_stop["elapsed_s"] >= spent  # the time before the stop is never lost


@pytest.mark.parametrize("brackets", [1, 2, 3, 4, 7])
def test_the_planned_total_is_the_sum_over_its_brackets(brackets):
    # the protocol's brackets, written out (eta 3, budgets 10/30/90): they cycle s = 2, 1, 0
    sizes = {2: [(9, 10), (3, 30), (1, 90)], 1: [(3, 30), (1, 90)], 0: [(3, 90)]}
    per_bracket = {s: sum(n * budget for n, budget in rungs) for s, rungs in sizes.items()}
    assert per_bracket == {2: 270, 1: 180, 0: 270}
    expected = sum(per_bracket[[2, 1, 0][i % 3]] for i in range(brackets)) * 2  # 2 seeds
    conf = typed_conf(
        "dehb",
        OmegaConf.create(
            {"fidelity": {"max": 90}, "limits": {"brackets": brackets}, "seeds": {"values": [1, 2]}}
        ),
    )
    space = {"x": "interval(0.0, 1.0)"}
    record = plan("dehb", replace(conf, params=space), []).record
    assert record["total_env_steps"] == expected


def _maximised(p, job):
    return Outcome(True, values=(-_value(p),))


def test_a_maximised_tasks_incumbent_has_one_sign_everywhere(tmp_path):
    loop, _ = _loop(tmp_path, _maximised, direction="maximize")
    loop.run()
    trials = _trials(tmp_path)
    best = max((t for t in trials if t["budget"] == 90), key=lambda t: t["value"])
    assert best["value"] < 0 and best["fitness"] == -best["value"]
    incumbents = [json.loads(x) for x in (tmp_path / "incumbent.jsonl").read_text().splitlines()]
    results = OmegaConf.load(tmp_path / "optimization_results.yaml")
    assert incumbents[-1]["value"] == results.best_value == best["value"]
    assert incumbents[-1]["trial_id"] == results.trial_id == best["trial_id"]
    values = [i["value"] for i in incumbents]
    assert values == sorted(values)  # a maximised incumbent only rises


class _SlowToAnswer(FunctionBackend):
    """Its first polls find nothing finished, as while a job hangs."""

    def __init__(self, fn, silent_polls):
        super().__init__(fn, order_seed=None)
        self.silent_polls = silent_polls

    def poll(self):
        if self.silent_polls > 0 and self.running:
            self.silent_polls -= 1
            return []
        return super().poll()


def test_a_driver_waiting_for_results_says_which_job_it_waits_for(tmp_path, caplog, monkeypatch):
    from hydra_plugins.hpo_rs_sweeper import _loop as loop_module

    monkeypatch.setattr(loop_module, "STILL_WAITING_S", 0.0)  # say it at every empty poll
    loop, _ = _loop(tmp_path, brackets=1, max_trials=1)
    loop.backend = _SlowToAnswer(ok, silent_polls=3)
    with caplog.at_level("INFO", logger="hydra_plugins.hpo_rs_sweeper._loop"):
        loop.run()
    waiting = [r.getMessage() for r in caplog.records if "[sweep] waiting:" in r.getMessage()]
    assert len(waiting) == 3
    assert re.search(r"the oldest, job j0 \(trial 0, seed 1\), running for 0:00:0\d", waiting[0])


# ---- a third optimiser, from here: the registry is the only place it is named ----------------


class _ThirdSearch(RandomSearch):
    """Random search under another name: what matters is that no plugin file knows it."""

    name = "third"


@dataclass
class _ThirdConf(SweeperConf):
    """Its settings: the shared ones (a real third optimiser adds its own fields)."""

    _target_: str = "test_loop.ThirdSweeper"


def _third_entry():
    from hydra_plugins.hpo_rs_sweeper.api import OptimizerEntry

    return OptimizerEntry(
        make=lambda space, schedule, conf, n: _ThirdSearch(
            space, schedule, conf.seed, max_trials=n
        ),
        cost=lambda schedule, conf, n, seeds: {"total_env_steps": n * schedule.budgets[-1] * seeds},
        schema=_ThirdConf,
    )


def test_a_third_optimiser_registered_elsewhere_sweeps_and_resumes(tmp_path, monkeypatch):
    from hydra_plugins.hpo_rs_sweeper.api import OPTIMIZERS

    monkeypatch.setitem(OPTIMIZERS, "third", _third_entry())
    raw = {"fidelity": {"max": 90, "key": "budget"}, "limits": {"n_trials": 6}, "seeds": {"values": [1, 2]}}  # fmt: skip
    space = {"x": "interval(-5.0, 5.0)", "y": "interval(-5.0, 5.0)"}
    sweep = plan("third", replace(typed_conf("third", OmegaConf.create(raw)), params=space), [])
    assert sweep.record["total_env_steps"] == 6 * 90 * 2 and sweep.header["algorithm"] == "third"

    def loop_in(folder, **backend):
        return SweepLoop(
            sweep.new_optimizer(),
            FunctionBackend(ok, order_by_content=True, **backend),
            sweep.conf,
            folder,
            lambda o: None,
            header=sweep.header,
            max_trials=sweep.n_trials,
        )

    loop_in(tmp_path / "ref").run()
    crashed = loop_in(tmp_path / "s", crash_after_polls=5)
    with pytest.raises(KeyboardInterrupt):
        crashed.run()
    resumed = loop_in(tmp_path / "s")
    resumed.replay()
    resumed.run()
    key = lambda t: (t["trial_id"], t["config"], t["budget"], t["seed_values"])  # noqa: E731
    assert [key(t) for t in _trials(tmp_path / "s")] == [key(t) for t in _trials(tmp_path / "ref")]
    assert len(_trials(tmp_path / "s")) == 6
    assert OmegaConf.load(tmp_path / "s" / "optimization_results.yaml").name == "third"


def test_a_warm_start_is_refused_at_the_plan_for_an_optimiser_that_declares_none(
    tmp_path, monkeypatch
):
    from hydra_plugins.hpo_rs_sweeper.api import OPTIMIZERS

    monkeypatch.setitem(OPTIMIZERS, "third", _third_entry())  # its entry has no warm_start
    earlier = tmp_path / "earlier.yaml"
    earlier.write_text("- {x: 1.0, y: 2.0}\n")
    raw = {"fidelity": {"max": 90, "key": "budget"}, "limits": {"n_trials": 6}, "warm_start": [str(earlier)]}  # fmt: skip
    space = {"x": "interval(-5.0, 5.0)", "y": "interval(-5.0, 5.0)"}

    def conf(name):
        return replace(typed_conf(name, OmegaConf.create(raw)), params=space)

    said = (
        r"^`hydra.sweeper.warm_start`: the third optimiser takes no warm start \(its registry "
        r"entry declares none\); those that do: dehb, random$"
    )
    with pytest.raises(SearchSpaceError, match=said):
        plan("third", conf("third"), [])
    # the same configuration warm-starts the built-ins: their first trial
    for name in ("dehb", "random"):
        assert plan(name, conf(name), []).new_optimizer().ask().config == {"x": 1.0, "y": 2.0}
