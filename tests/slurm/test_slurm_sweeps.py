"""Sweeps of the tiny synthetic app on a real SLURM cluster (`hydra/launcher=submitit_slurm`).

Same seed, same trials as the local run; a failing job is retried, then recorded; a cancelled
job and a job past its time limit are recorded as failed and the sweep finishes.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.slurm.conftest import sacct_states

# one worker for every slurm test (make test: xdist --dist loadgroup); the cluster is one node
pytestmark = [pytest.mark.slurm, pytest.mark.slow, pytest.mark.xdist_group("slurm")]

APP = Path(__file__).resolve().parents[1] / "plugin" / "app" / "app.py"
ONE_BRACKET = ("hydra.sweeper.limits.brackets=1", "hydra.sweeper.seeds.values=[1]")


def _slurm(sweep_dir: Path) -> list[str]:
    return [
        "hydra/launcher=submitit_slurm",
        f"hydra.launcher.submitit_folder={sweep_dir}/.submitit/%j",
        "hydra.launcher.cpus_per_task=1",
        "hydra.launcher.timeout_min=5",
    ]


def _sweep(
    env: dict[str, str], sweep_dir: Path, *overrides: str, wait: bool = True
) -> subprocess.CompletedProcess[str] | subprocess.Popen[str]:
    env = {**env, "SWEEP_DIR": str(sweep_dir), "HYDRA_FULL_ERROR": "1"}
    cmd = [sys.executable, str(APP), "-m", *overrides]
    if not wait:
        return subprocess.Popen(
            cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)


def _trials(sweep_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (sweep_dir / "trials.jsonl").read_text().splitlines()]


def _key(trials: list[dict]) -> list[tuple]:
    return [(t["trial_id"], t["config"], t["budget"], t["value"], t["status"]) for t in trials]


def _slurm_ids(sweep_dir: Path) -> list[str]:
    return sorted(p.name for p in (sweep_dir / ".submitit").iterdir() if p.name.isdigit())


def test_a_slurm_sweep_has_the_local_sweeps_trials(slurm_env, tmp_path):
    common = (*ONE_BRACKET, "hydra.sweeper.n_workers=1")
    on_slurm = _sweep(slurm_env, tmp_path / "slurm", *_slurm(tmp_path / "slurm"), *common)
    assert on_slurm.returncode == 0, on_slurm.stderr[-3000:]
    local = _sweep(
        slurm_env,
        tmp_path / "local",
        "hydra/launcher=submitit_local",
        f"hydra.launcher.submitit_folder={tmp_path}/local/.submitit/%j",
        *common,
    )
    assert local.returncode == 0, local.stderr[-3000:]
    trials = _trials(tmp_path / "slurm")
    assert len(trials) == 13 and _key(trials) == _key(_trials(tmp_path / "local"))
    # every job really went through SLURM and its accounting
    ids = _slurm_ids(tmp_path / "slurm")
    assert len(ids) == 13
    assert set(sacct_states(slurm_env, ids).values()) == {"COMPLETED"}


def test_a_failing_slurm_job_is_retried_then_recorded(slurm_env, tmp_path):
    out = _sweep(
        slurm_env,
        tmp_path / "s",
        *_slurm(tmp_path / "s"),
        *ONE_BRACKET,
        "fail_jobs=[3]",
        "hydra.sweeper.failure.max_retries=1",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(tmp_path / "s")
    assert len(trials) == 13 and all(t["status"] == "ok" for t in trials)
    retried = [t for t in trials if t["retries"]]
    assert len(retried) == 1 and "injected failure in job 3" in retried[0]["errors"][0]
    assert sorted(n for t in trials for n in t["job_nums"]) == sorted(set(range(14)) - {3})


def test_cancelled_and_timed_out_jobs_are_recorded_failed_without_hanging(slurm_env, tmp_path):
    sweep_dir = tmp_path / "s"
    # job 0 hangs past its 1-minute limit; job 1 hangs until the test cancels it
    proc = _sweep(
        slurm_env,
        sweep_dir,
        *_slurm(sweep_dir),
        "hydra.launcher.timeout_min=1",
        "hydra.launcher.signal_delay_s=10",
        *ONE_BRACKET,
        "hang_jobs=[0,1]",
        "hydra.sweeper.failure.max_retries=0",
        "hydra.sweeper.failure.max_failure_rate=1.0",
        wait=False,
    )
    assert isinstance(proc, subprocess.Popen)
    try:
        marker = sweep_dir / "hang_1.id"
        deadline = time.time() + 120
        while not marker.is_file() and time.time() < deadline:
            time.sleep(0.5)
        assert marker.is_file(), "job 1 never started"
        cancelled = marker.read_text().strip()
        subprocess.run(["scancel", cancelled], env=slurm_env, check=True)
        output, _ = proc.communicate(timeout=600)
    finally:
        proc.kill()
    assert proc.returncode == 0, output[-3000:]
    timed_out = (sweep_dir / "hang_0.id").read_text().strip()
    states = sacct_states(slurm_env, [timed_out, cancelled])
    assert states[cancelled].startswith("CANCELLED")
    # SLURM warns the job signal_delay_s before its limit; submitit's handler then ends it
    # (COMPLETED, "timed-out") rather than being killed (TIMEOUT): either way it failed
    assert states[timed_out] in ("TIMEOUT", "COMPLETED")
    trials = _trials(sweep_dir)
    assert len(trials) == 13
    by_job = {n: t for t in trials for n in t["job_nums"]}
    for job in (0, 1):
        assert by_job[job]["status"] == "failed" and by_job[job]["errors"], by_job[job]
    # submitit's handler caught SLURM's warning ("timed-out"), or SLURM's clock got there first
    # (SLURM checks its signal times coarsely): the error names the time limit either way
    timed_out_error = by_job[0]["errors"][0]
    assert "timed-out" in timed_out_error or "state: TIMEOUT" in timed_out_error, timed_out_error
    assert "UncompletedJobError" in by_job[1]["errors"][0]
    assert "CANCELLED" in by_job[1]["errors"][0], by_job[1]["errors"][0]
    assert all(t["status"] == "ok" for n, t in by_job.items() if n not in (0, 1))
