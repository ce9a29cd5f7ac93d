"""Warm workers (`hydra.sweeper.warm_workers=true`): jobs in long-lived local processes.

Real processes throughout: the tiny app's sweeps, a worker killed mid-job, the driver killed
with -9 mid-sweep, then resumed.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
from test_packs import PACKED
from test_sweeps import APP, _sweep, _trials, _wait_until

WARM = ("hydra/launcher=submitit_local", "hydra.sweeper.warm_workers=true")
ENV = {"PYTHONPATH": str(APP.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _same(trials: list[dict]) -> list[tuple]:
    return [(t["config"], t["budget"], t["value"], t["status"]) for t in trials]


def _pids(sweep_dir: Path, name: str) -> set[str]:
    return {p.read_text() for p in sweep_dir.glob(f"*/{name}")}


def _alive(pid: str) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.parametrize("packed", [(), PACKED], ids=["one_run_a_job", "packed"])
def test_warm_workers_run_every_job_in_n_processes_with_the_trials_of_fresh_ones(tmp_path, packed):
    common = ("hydra.sweeper.n_workers=1", "hydra.sweeper.limits.n_trials=5", *packed)
    fresh = _sweep(tmp_path / "fresh", "hydra/launcher=submitit_local", *common, env=ENV)
    warm = _sweep(tmp_path / "warm", *WARM, *common, env=ENV)
    for out in (fresh, warm):
        assert out.returncode == 0, out.stderr[-3000:]
    assert _same(_trials(tmp_path / "warm")) == _same(_trials(tmp_path / "fresh"))
    name = "packed.txt" if packed else "pid.txt"
    assert len(_pids(tmp_path / "warm", name)) == 1  # one worker ran every job
    assert len(_pids(tmp_path / "fresh", name)) > 1  # a process a job
    assert "warm job" in warm.stdout + warm.stderr
    assert (tmp_path / "warm" / ".warm" / "worker_0.log").is_file()
    assert not any(_alive(pid) for pid in _pids(tmp_path / "warm", name))  # ended with the sweep


@pytest.mark.slow
def test_a_worker_that_dies_fails_its_job_with_a_word_and_a_fresh_worker_runs_the_retry(
    tmp_path,
):
    out = _sweep(tmp_path / "s", *WARM, "die_jobs=[2]", "hydra.sweeper.limits.n_trials=4", env=ENV)
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(tmp_path / "s")
    assert len(trials) == 4 and all(t["status"] == "ok" for t in trials)
    errors = [error for t in trials for error in t["errors"]]
    assert len(errors) == 1 and "warm worker running this job died (killed by signal 9" in errors[0]
    assert [t["retries"] for t in trials].count(1) == 1
    assert len(_pids(tmp_path / "s", "pid.txt")) == 3  # two workers, then one fresh in its place


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGINT], ids=["kill_9", "ctrl_c"])
def test_a_driver_killed_or_stopped_leaves_no_worker_and_resume_ends_as_an_unbroken_sweep(
    tmp_path, signum
):
    slow = (
        *WARM,
        *PACKED,
        "hydra.sweeper.limits.brackets=1",
        "hydra.sweeper.n_workers=1",
        "sleep_per_budget=0.03",
        "hydra.sweeper.limits.n_trials=6",
    )
    reference = _sweep(tmp_path / "ref", *slow, env=ENV)
    assert reference.returncode == 0, reference.stderr[-2000:]
    events = tmp_path / "s" / "sweeper_events.jsonl"
    driver = _sweep(tmp_path / "s", *slow, wait=False, env=ENV)
    _wait_until(lambda: events.exists() and events.read_text().count('"pack"') >= 12)
    driver.send_signal(signum)  # the driver alone: Ctrl-C in a terminal reaches workers too
    assert driver.wait(timeout=60) != 0
    time.sleep(0.3)  # the killed pack's members write their folders first
    workers = _pids(tmp_path / "s", "packed.txt")
    assert workers
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(pid) for pid in workers):
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in workers), "a warm worker outlived its killed driver"
    resumed = _sweep(tmp_path / "s", *slow, "hydra.sweeper.resume=true", env=ENV)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert _same(_trials(tmp_path / "s")) == _same(_trials(tmp_path / "ref"))
    assert "in flight when the last driver ended: run again" in resumed.stdout


def test_warm_workers_are_refused_with_a_batch_mode_before_any_job(tmp_path):
    out = _sweep(tmp_path / "s", *WARM, "hydra.sweeper.mode=batch", env=ENV)
    assert out.returncode != 0
    assert "hydra.sweeper.warm_workers=true" in out.stderr and "mode batch" in out.stderr
    assert not (tmp_path / "s" / "0").exists()
