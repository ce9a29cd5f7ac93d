"""A requested stop and a quiet wait in-process: what each cancels, journals and says.

A backend whose jobs die with the driver (local processes) has its in-flight jobs cancelled,
each by its own id; one whose jobs outlive it (SLURM) keeps them to re-attach on resume.
"""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from helpers_backend import FunctionBackend, StepClock, make_conf
from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._loop import DriverStopped, SweepLoop
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace


def _stopping_loop(tmp_path, outlive: bool, stop_at_job: int = 4):
    space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=0)
    opt = DEHB(space, make_schedule(9, None, 3, 1), 0, max_brackets=1)
    loop: SweepLoop

    def job(p, job_num):
        if job_num == stop_at_job:
            loop.request_stop("SIGTERM")
        return Outcome(True, values=(p["x"],))

    backend = FunctionBackend(job, order_seed=None)
    backend.jobs_outlive_driver = outlive  # type: ignore[misc]
    loop = SweepLoop(
        opt, backend, make_conf(n_workers=3, seeds=[1]), tmp_path, lambda o: None, clock=StepClock()
    )
    return loop, backend


def _events(tmp_path):
    return [json.loads(x) for x in (tmp_path / "sweeper_events.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("outlive", [False, True])
def test_a_stop_cancels_only_jobs_that_die_with_the_driver_and_journals_its_reason(
    tmp_path, outlive
):
    loop, backend = _stopping_loop(tmp_path, outlive)
    with pytest.raises(DriverStopped) as stopped:
        loop.run()
    events = _events(tmp_path)
    submitted = {(e["trial_id"], e["run"]): e["job_id"] for e in events if e["type"] == "submit"}
    for e in events:
        if e["type"] == "result":
            submitted.pop((e["trial_id"], e["run"]))
    in_flight = sorted(submitted.values())
    assert len(in_flight) == 2  # three workers, one job just finished
    if outlive:
        assert backend.cancelled == [] and sorted(backend.running) == in_flight
        said = "jobs in flight left running, to be re-attached"
    else:
        assert sorted(backend.cancelled) == in_flight  # each by its own id
        said = "2 job(s) in flight cancelled, to be run again"
    finished = len(loop.state.trials)
    assert str(stopped.value) == (
        f"stopped by SIGTERM with {finished} trials finished: {said} on resume "
        "(hydra.sweeper.resume=true)"
    )
    stop = events[-1]
    assert stop["type"] == "stop" and stop["reason"] == "SIGTERM"
    assert stop["time"] > 1000.0  # the clock's reading, not a default
    assert stop["elapsed_s"] == pytest.approx(stop["time"] - 1000.0, abs=3.0)


def test_the_still_waiting_line_comes_once_per_quiet_period_at_its_boundary(
    tmp_path, caplog, monkeypatch
):
    from hydra_plugins.hpo_rs_sweeper import _loop as loop_module

    monkeypatch.setattr(loop_module, "waiting_line", lambda pending, now, last: f"at {now}")
    readings = [1000.0]
    loop, _ = _stopping_loop(tmp_path, outlive=False)
    loop.clock = lambda: readings[0]
    loop._quiet_since = 1000.0
    said = []
    with caplog.at_level("INFO", logger="hydra_plugins.hpo_rs_sweeper._loop"):
        for now in (1299.999, 1300.0, 1300.5, 1599.0, 1600.0):
            readings[0] = now
            loop._say_still_waiting()
            said += [r.getMessage() for r in caplog.records]
            caplog.clear()
    assert loop_module.STILL_WAITING_S == 300.0
    assert said == ["[sweep] at 1300.0", "[sweep] at 1600.0"]


def test_an_abort_cancels_each_job_in_flight_and_journals_when(tmp_path):
    from hydra_plugins.hpo_rs_sweeper._loop import SweepAborted

    space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=0)
    opt = DEHB(space, make_schedule(9, None, 3, 1), 0, max_brackets=1)
    backend = FunctionBackend(lambda p, job: Outcome(False, error="boom"), order_seed=None)
    conf = make_conf(n_workers=3, seeds=[1], max_retries=0, max_failure_rate=0.0)
    conf = replace(conf, failure=replace(conf.failure, min_trials=1))
    loop = SweepLoop(opt, backend, conf, tmp_path, lambda o: None, clock=StepClock())
    with pytest.raises(SweepAborted):
        loop.run()
    events = _events(tmp_path)
    cancels = [e for e in events if e["type"] == "cancel"]
    assert cancels and all(e["time"] > 1000.0 for e in cancels)
    assert len(backend.cancelled) == 2 and not backend.running  # the two still in flight
    trials = [json.loads(x) for x in (tmp_path / "trials.jsonl").read_text().splitlines()]
    assert all(t["asked_at"] > 1000.0 for t in trials)  # the ask's time, journaled
