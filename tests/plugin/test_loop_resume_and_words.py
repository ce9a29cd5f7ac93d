"""The loop's resume of jobs left in flight, its wiring, and the words it says, in-process.

Jobs run through `FunctionBackend` (helpers_backend.py); the real backends' resume (SLURM jobs
re-attached, local ones rerun) is exercised with real processes in test_sweeps.py.
"""

from __future__ import annotations

import errno
import json
import os

import pytest
from helpers_backend import FunctionBackend, make_conf, unit_interval_loop
from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._files import DiskFullError, HeldLock, LockLostError

LOGGER = "hydra_plugins.hpo_rs_sweeper._loop"


def ok(p, job):
    return Outcome(True, values=(p["x"] + 0.01 * p["seed"],))


def _loop(tmp_path, backend, **options):
    return unit_interval_loop(tmp_path, backend, **({"seeds": [1, 2], "n_workers": 3} | options))


def _events(tmp_path):
    return [json.loads(x) for x in (tmp_path / "sweeper_events.jsonl").read_text().splitlines()]


def _job_two_fails_once(message):
    """Job 1 (trial 0, seed 2) fails retryably with `message`; every other job succeeds."""
    return lambda p, job: Outcome(False, error=message) if job == 1 else ok(p, job)


class _Reattaching(FunctionBackend):
    """Re-attaches the jobs of `alive` (as SLURM jobs outlive their driver); not the others."""

    def __init__(self, fn, alive):
        super().__init__(fn, order_seed=None)
        self.alive, self.attached = alive, []

    def attach(self, job_id):
        self.attached.append(job_id)
        if job_id in self.alive:
            self.running[job_id] = self.alive[job_id]
            return True
        return False


def test_jobs_left_in_flight_are_reattached_or_rerun_in_job_order_and_each_is_named(
    tmp_path, caplog
):
    # capacity 3, jobs finish in submission order, one per poll: j0 ok; j1 (trial 0 seed 2)
    # fails and is retried as j4; the driver dies at the third poll with j2, j3, j4 in flight
    first = FunctionBackend(_job_two_fails_once("boom"), order_seed=None, crash_after_polls=2)
    with caplog.at_level("WARNING", logger=LOGGER), pytest.raises(KeyboardInterrupt):
        _loop(tmp_path, first).run()
    assert caplog.messages == ["trial 0 seed 2 attempt 1 failed: boom; retrying"]
    assert sorted(first.running) == ["j2", "j3", "j4"]
    caplog.clear()
    backend = _Reattaching(ok, alive={"j3": first.running["j3"]})
    resumed = _loop(tmp_path, backend)
    resumed.replay()
    with caplog.at_level("INFO", logger=LOGGER):
        resumed.run()
    # job order, not trial order (j4 is trial 0's retry): each one asked, only j3 alive
    assert backend.attached == ["j2", "j3", "j4"]
    said = [m for m in caplog.messages if "in flight when the last driver ended" in m]
    assert said == [
        "job j2 (trial 1, seed 1), in flight when the last driver ended: run again",
        "job j3 (trial 1, seed 2), in flight when the last driver ended: re-attached",
        "job j4 (trial 0, seed 2), in flight when the last driver ended: run again",
    ]
    reruns = {num: overrides for overrides, num in backend.submitted[:2]}
    assert sorted(reruns) == [5, 6]  # new job numbers, in the order of the jobs they replace
    assert reruns[5] == first.submitted[2][0] and reruns[6] == first.submitted[4][0]
    trials = {t.trial_id: t for t in resumed.state.trials}
    assert trials[0].retries == 1 and trials[0].errors == ["boom"]
    assert trials[1].job_ids == ["j5", "j3"]  # seed 1 rerun as j5, seed 2 re-attached


def test_a_trial_whose_last_result_was_journaled_but_not_its_tell_is_told_on_resume(tmp_path):
    reference = _loop(tmp_path / "ref", FunctionBackend(ok, order_seed=None))
    reference.run()
    events = tmp_path / "ref" / "sweeper_events.jsonl"
    lines = events.read_text().splitlines(keepends=True)
    first_tell = next(i for i, line in enumerate(lines) if json.loads(line)["type"] == "tell")
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "sweeper_events.jsonl").write_text("".join(lines[:first_tell]))
    resumed = _loop(tmp_path / "s", FunctionBackend(ok, order_seed=None))
    resumed.replay()
    assert resumed.state.trials == [] and resumed.state.pending[0].done
    resumed.run()
    key = lambda t: (t.trial_id, t.config, t.budget, t.seed_values, t.status)  # noqa: E731
    assert sorted(map(key, resumed.state.trials)) == sorted(map(key, reference.state.trials))


def test_a_failure_without_a_message_is_retried_and_recorded_as_an_unknown_error(tmp_path, caplog):
    with caplog.at_level("WARNING", logger=LOGGER):
        loop = _loop(tmp_path, FunctionBackend(_job_two_fails_once(None), order_seed=None))
        loop.run()
    assert caplog.messages == ["trial 0 seed 2 attempt 1 failed: unknown error; retrying"]
    first = next(t for t in loop.state.trials if t.trial_id == 0)
    assert first.errors == ["unknown error"] and first.status == "ok"


def test_every_journal_line_carries_a_clock_reading_and_each_intent_its_jobs_command(tmp_path):
    backend = FunctionBackend(_job_two_fails_once("boom"), order_seed=None)
    _loop(tmp_path, backend).run()  # a retry among them: a reserve line
    events = _events(tmp_path)
    assert {"header", "ask", "intent", "submit", "result", "reserve", "tell", "stop"} <= {
        e["type"] for e in events
    }
    times = [e["time"] for e in events]
    assert all(t > 1000.0 for t in times) and times == sorted(times)  # StepClock's readings
    intents = {e["job_num"]: e["overrides"] for e in events if e["type"] == "intent"}
    assert intents == {num: overrides for overrides, num in backend.submitted}


def test_a_resume_with_the_same_task_config_journals_its_header_once(tmp_path):
    _loop(tmp_path, FunctionBackend(ok), max_trials=2).run()
    resumed = _loop(tmp_path, FunctionBackend(ok), max_trials=4)
    resumed.replay()
    resumed.run()
    assert len(resumed.state.trials) == 4
    assert [e["type"] for e in _events(tmp_path)].count("header") == 1


def test_without_a_worker_count_the_loop_fills_every_core(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 7)
    assert make_conf(n_workers=None).workers == 7
    assert _loop(tmp_path, FunctionBackend(ok), n_workers=None).capacity == 7
    assert _loop(tmp_path / "b", FunctionBackend(ok), capacity=2).capacity == 2  # given wins
    monkeypatch.setattr(os, "cpu_count", lambda: None)  # os.cpu_count: None when unknown
    assert make_conf(n_workers=None).workers == 1
    assert make_conf(n_workers=4).workers == 4


def test_a_driver_whose_lock_was_taken_writes_nothing(tmp_path):
    lock_file = tmp_path / "lock"
    lock_file.write_text("")
    lost = HeldLock(lock_file, (0, 0), folder_locked=False)  # not the inode it locked
    with pytest.raises(LockLostError, match="was deleted or replaced while this driver"):
        _loop(tmp_path, FunctionBackend(ok), lock=lost).run()
    journal = tmp_path / "sweeper_events.jsonl"
    assert not journal.exists() or journal.read_text() == ""


class _FullDisk(FunctionBackend):
    """The job's folder cannot be written: the device is full."""

    def submit(self, overrides, job_num):
        raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_while_launching_a_job_names_the_sweep_dir_and_what_to_do(tmp_path):
    with pytest.raises(DiskFullError) as caught:
        _loop(tmp_path, _FullDisk(ok)).run()
    assert str(caught.value).startswith(
        f"[Errno {errno.ENOSPC}] no space left on the device of {tmp_path} while writing its "
        "files or a job's; everything written before is intact"
    )


class _Hanging(FunctionBackend):
    """Job 0 finishes only after `polls` empty polls: a job running past the wall time."""

    def __init__(self, fn, polls):
        super().__init__(fn, order_seed=None)
        self.polls_left = polls

    def poll(self):
        if "j0" in self.running and self.polls_left > 0:
            self.polls_left -= 1
            return []
        return super().poll()


@pytest.mark.parametrize("mode", ["cancel", "drain"])
def test_a_job_running_past_the_wall_time_is_cancelled_or_drained_as_configured(tmp_path, mode):
    backend = _Hanging(ok, polls=200)  # StepClock: a second per reading, 200+ readings
    # one worker: while j0 runs no other trial is asked, so only the wall time can end it
    loop = _loop(tmp_path, backend, seeds=[1], n_workers=1, max_wall_s=30.0, on_exhaustion=mode)
    loop.run()
    if mode == "cancel":
        assert backend.cancelled == ["j0"] and loop.state.trials == []
        assert backend.polls_left > 0  # it stopped waiting at the limit
    else:
        assert backend.cancelled == [] and [t.status for t in loop.state.trials] == ["ok"]


class _QuietAfterTheFirst(FunctionBackend):
    """After the first result, `silent` polls find nothing finished."""

    def __init__(self, fn, silent):
        super().__init__(fn, order_seed=None)
        self.silent, self.results = silent, 0

    def poll(self):
        if self.results and self.silent > 0:
            self.silent -= 1
            return []
        finished = super().poll()
        self.results += len(finished)
        return finished


def test_a_driver_waiting_after_a_result_counts_from_that_result(tmp_path, caplog, monkeypatch):
    from hydra_plugins.hpo_rs_sweeper import _loop as loop_module

    monkeypatch.setattr(loop_module, "STILL_WAITING_S", 0.0)  # say it at every empty poll
    loop = _loop(tmp_path, _QuietAfterTheFirst(ok, silent=2), max_trials=1)
    with caplog.at_level("INFO", logger=LOGGER):
        loop.run()
    waiting = [m for m in caplog.messages if m.startswith("[sweep] waiting:")]
    assert len(waiting) == 2
    # the clock reads 1 s more each time: the result a few readings ago, the job long before
    assert "1 job(s) in flight, no result for 0:00:0" in waiting[0]
    assert "the oldest, job j1 (trial 0, seed 2), running for 0:00:" in waiting[0]


def test_a_retried_job_of_all_seeds_reserves_every_seeds_budget_again(tmp_path):
    def first_fails(p, job):  # one job trains both seeds (seeds.mode=all): two values
        return Outcome(False, error="boom") if job == 0 else Outcome(True, (p["x"], p["x"]))

    backend = FunctionBackend(first_fails, order_seed=None)
    loop = _loop(tmp_path, backend, seed_mode="all", max_trials=1)
    loop.run()
    (trial,) = loop.state.trials
    assert trial.budget == 1 and trial.retries == 1 and trial.status == "ok"
    # asked: 1 step x 2 seeds; the retry spends both again; the task reported no steps
    assert loop.state.reserved_steps == 2 * 2 * trial.budget
    reserve = next(e for e in _events(tmp_path) if e["type"] == "reserve")
    assert reserve["steps"] == 2 * trial.budget and reserve["error"] == "boom"
