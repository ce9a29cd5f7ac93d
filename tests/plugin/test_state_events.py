"""The sweep state fed journal events by hand: what each event kind changes, at its edges.

The loop's tests reach these through whole sweeps; here each rule is checked on events the
test writes, with the expected numbers derived in the test.
"""

from __future__ import annotations

import math

import pytest
from helpers_backend import make_conf
from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._events import (
    Ask,
    Cancel,
    Header,
    Intent,
    Reserve,
    Result,
    Stop,
    Submit,
    Tell,
)
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace
from hydra_plugins.hpo_rs_sweeper._state import SweepState


def _state(tmp_path, **conf):
    space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=0)
    opt = DEHB(space, make_schedule(9, None, 3, 1), 0, max_brackets=2)
    return SweepState(opt, tmp_path, make_conf(**conf))


def _ask(state, seeds=(1,), time=10.0):
    """The optimizer's next trial, asked and journaled as the loop does."""
    trial = state.opt.ask()
    reserved = trial.budget * sum(len(s) if isinstance(s, tuple) else 1 for s in seeds)
    state.apply(Ask(trial, ("x=0.5",), tuple(seeds), reserved, time))
    return trial


def test_only_a_tell_that_moves_the_incumbent_reports_a_change(tmp_path):
    state = _state(tmp_path, incumbent="any_fidelity")
    trial = _ask(state)
    quiet = [
        Header({"algorithm": "dehb"}, 1.0),
        Intent(0, ("x=0.5", "seed=1"), 2.0),
        Submit(trial.trial_id, 0, "j0", 0, 0, 3.0),
        Result(trial.trial_id, 0, Outcome(True, (1.0,)), (), 4.0),
        Stop(4.0, 5.0),
    ]
    assert [state.apply(event) for event in quiet] == [False] * len(quiet)
    tell = Tell(trial.trial_id, "ok", 1.0, 1.0, (1.0,), (), 6.0)
    assert state.apply(tell) is True  # the first value is the incumbent


def test_seconds_per_step_come_from_successful_runs_only(tmp_path):
    state = _state(tmp_path, seeds=[1, 2])
    trial = _ask(state, seeds=(1, 2))
    assert trial.budget == 1  # the lowest rung of max 9, eta 3: a budget of one step
    state.apply(Submit(trial.trial_id, 0, "j0", 0, 0, 100.0))
    state.apply(Submit(trial.trial_id, 1, "j1", 1, 0, 100.0))
    # the failure took 1000 s: a broken job says nothing about how fast the task trains
    state.apply(Result(trial.trial_id, 1, Outcome(False, error="boom"), ("boom",), 1100.0))
    assert state.seconds_per_step == 0.0
    state.apply(Result(trial.trial_id, 0, Outcome(True, (1.0,)), (), 107.0))
    assert state.seconds_per_step == 7.0  # (107 - 100) s over a budget of 1


def test_a_retry_and_a_result_of_all_seeds_in_one_job_count_every_seed(tmp_path):
    state = _state(tmp_path, seeds=[1, 2, 3], seed_mode="all")
    trial = _ask(state, seeds=((1, 2, 3),))
    asked = state.reserved_steps
    assert asked == 3 * trial.budget
    state.apply(Submit(trial.trial_id, 0, "j0", 0, 0, 1.0))
    state.apply(Reserve(trial.trial_id, 3 * trial.budget, 2.0, 0, None))
    run = state.pending[trial.trial_id].runs[0]
    assert run.errors == ["unknown error"] and run.attempt == 1 and run.job_id is None
    assert "j0" not in state.job_to_run
    state.apply(Submit(trial.trial_id, 0, "j1", 1, 1, 3.0))
    state.apply(Result(trial.trial_id, 0, Outcome(True, (1.0, 2.0, 3.0)), ("x",), 4.0))
    # nominal cost: the budget for each of the three seeds, asked once and retried once
    assert state.reserved_steps == 2 * 3 * trial.budget
    trained = 5
    other = _state(tmp_path / "b", seeds=[1, 2, 3], seed_mode="all")
    second = _ask(other, seeds=((1, 2, 3),))
    other.apply(Submit(second.trial_id, 0, "j0", 0, 0, 1.0))
    outcome = Outcome(True, (1.0, 2.0, 3.0), env_steps=trained)
    other.apply(Result(second.trial_id, 0, outcome, (), 2.0))
    assert other.reserved_steps == trained  # what the task reported it trained


def test_a_journal_without_intent_lines_still_never_reuses_a_job_number(tmp_path):
    """Journals older than the intent event number their jobs by the submits alone."""
    state = _state(tmp_path)
    trial = _ask(state)
    state.apply(Submit(trial.trial_id, 0, "j4", 4, 0, 1.0))
    assert state.next_job_num == 5


def test_a_cancelled_trials_jobs_no_longer_map_to_it(tmp_path):
    state = _state(tmp_path, seeds=[1, 2])
    trial = _ask(state, seeds=(1, 2))
    state.apply(Submit(trial.trial_id, 0, "j0", 0, 0, 1.0))
    state.apply(Submit(trial.trial_id, 1, "j1", 1, 0, 1.0))
    state.apply(Cancel(trial.trial_id, 2.0))
    assert state.job_to_run == {} and state.pending == {}


@pytest.mark.parametrize(
    ("direction", "values", "worst"),
    [("minimize", (3.0, 9.0, 5.0), 9.0), ("maximize", (3.0, 9.0, 5.0), 3.0)],
)
def test_the_worst_value_seen_follows_the_tasks_direction(tmp_path, direction, values, worst):
    state = _state(tmp_path, direction=direction)
    sign = 1.0 if direction == "minimize" else -1.0
    for time, value in enumerate(values, start=1):
        trial = _ask(state)
        state.apply(Tell(trial.trial_id, "ok", value, sign * value, (value,), (), float(time)))
    failed = _ask(state)  # a failure told a value is no value seen: the worst stays
    state.apply(Tell(failed.trial_id, "failed", 1e9, sign * 1e9, (), ("boom",), 9.0))
    assert state.worst_raw == worst


STATE_LOGGER = "hydra_plugins.hpo_rs_sweeper._state"


@pytest.mark.parametrize(
    ("failed_value", "direction", "told", "fitness"),
    [("worst", "minimize", None, math.inf), (100.0, "maximize", 100.0, -100.0)],
)
def test_an_old_non_finite_tell_is_told_the_failure_value_and_says_so(
    tmp_path, caplog, failed_value, direction, told, fitness
):
    """Journals of before 2026-12 hold NaN failures and infinite means (the first trial here)."""
    state = _state(tmp_path, failed_value=failed_value, direction=direction)
    nan_failure = Tell(_ask(state).trial_id, "failed", None, math.nan, (), ("boom",), 1.0)
    infinite_mean = Tell(_ask(state).trial_id, "ok", math.inf, math.inf, (), (), 2.0)
    with caplog.at_level("WARNING", logger=STATE_LOGGER):
        state.apply(nan_failure)
        state.apply(infinite_mean)
    records = [(t.status, t.value, t.fitness) for t in state.trials]
    assert records == [("failed", told, fitness)] * 2
    assert caplog.messages == [
        f"the journal tells trial {trial} the non-finite value {shown} (journaled by an older "
        f"version); replayed as a failed trial with the value {told} "
        "(hydra.sweeper.failure.failed_value)"
        for trial, shown in ((0, "nan"), (1, "inf"))
    ]
