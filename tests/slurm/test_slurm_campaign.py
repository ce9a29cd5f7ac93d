"""A miniature campaign on a real SLURM cluster, the driver itself in a SLURM job.

LunarLander SAC at a tiny budget, two experiment cells (the baseline and random-search HPO),
2 optimisation runs x 2 evaluation seeds: every sweep trial and every evaluation training is
a SLURM job (the trainings one array per optimisation run), then `make tables figures`.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from analysis.io import read_evaluations
from tests.slurm.conftest import sacct_states, sacct_windows
from tests.smoke.helpers_campaign import TINY

# one worker for every slurm test (make test: xdist --dist loadgroup); the cluster is one node
pytestmark = [pytest.mark.slurm, pytest.mark.slow, pytest.mark.xdist_group("slurm")]

ROOT = Path(__file__).resolve().parents[2]

TINY_OVERRIDES = next(item for item in TINY if item.startswith("overrides=["))
TINY_ON_SLURM = [  # the local miniature, each job asking SLURM for 3 GB
    *TINY,
    "launcher=slurm",
    TINY_OVERRIDES.removesuffix("]") + ",hydra.launcher.mem_gb=3]",
]


def test_a_miniature_campaign_runs_on_slurm_and_feeds_the_tables(slurm_env, tmp_path):
    out = tmp_path / "campaign"
    driver = " ".join(
        [sys.executable, "-m", "launchers.campaign", "--preset", "smoke", "--out", str(out)]
        + [f"'{o}'" for o in TINY_ON_SLURM]
    )
    submitted = subprocess.run(
        [
            "sbatch",
            "--wait",
            "--parsable",
            "--cpus-per-task=1",
            "--mem=2G",
            "--time=30",
            f"--chdir={ROOT}",
            f"--output={tmp_path}/driver.log",
            f"--wrap={driver}",
        ],
        env=slurm_env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    driver_log = (tmp_path / "driver.log").read_text() if (tmp_path / "driver.log").exists() else ""
    assert submitted.returncode == 0, submitted.stderr[-2000:] + driver_log[-4000:]
    assert "trainings 6 run, 0 already done; 0 folder(s) left to another driver; 0 failed" in (
        driver_log
    ), driver_log[-3000:]

    table = read_evaluations(out)  # analysis validates the schema
    assert len(table) == 6
    assert set(table[table["hpo"] == "dehb"]["optimisation_seed"]) == {1, 2}
    # the evaluation trainings were SLURM array tasks, the sweeps' trials SLURM jobs
    arrays = sorted((out / "evaluations").glob("*/*/.submitit/[0-9]*_[0-9]*"))
    assert len(arrays) == 6, arrays
    array_ids = sorted({p.name.split("_")[0] for p in arrays})
    assert len(array_ids) == 3  # one array per optimisation run and one for the baseline
    trials = sorted((out / "sweeps").glob("*/run_*/.submitit/[0-9]*"))
    assert len(trials) == 4
    states = sacct_states(slurm_env, [*array_ids, *(p.name for p in trials)])
    assert set(states.values()) == {"COMPLETED"}, states
    # the two optimisation runs' sweeps were in flight at once: their jobs' windows overlap
    windows = sacct_windows(slurm_env, [p.name for p in trials])
    runs = [[windows[p.name] for p in trials if p.parts[-3] == run] for run in ("run_1", "run_2")]
    spans = [(min(s for s, _ in jobs), max(e for _, e in jobs)) for jobs in runs]
    assert spans[0][0] < spans[1][1] and spans[1][0] < spans[0][1], spans

    made = subprocess.run(
        [
            "make",
            "tables",
            "figures",
            f"RESULTS={out}",
            f"TABLES={tmp_path}/tables",
            f"FIGURES={tmp_path}/figures",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert made.returncode == 0, made.stdout[-2000:] + made.stderr[-2000:]
    assert (tmp_path / "tables" / "task_performance.csv").is_file()
    assert (tmp_path / "figures" / "sac_incumbent_performance.png").is_file()  # incumbents.csv


def test_a_killed_drivers_evaluation_array_is_re_attached_not_run_twice(slurm_env, tmp_path):
    """The driver (and its child that waits on the array) dies as a SLURM job's would; the
    next driver waits for the array it left running instead of submitting another."""
    import os
    import signal
    import time

    out = tmp_path / "campaign"
    command = [
        sys.executable,
        "-m",
        "launchers.campaign",
        "--preset",
        "smoke",
        "--out",
        str(out),
        *TINY_ON_SLURM,
        "experiments=[base/base]",
    ]
    env = {**slurm_env, "JAX_PLATFORMS": "cpu"}
    first = subprocess.Popen(
        command, cwd=ROOT, env=env, start_new_session=True, stdout=subprocess.DEVNULL
    )
    folder = out / "evaluations" / "lunarlander_sac_single_base-base" / "baseline"
    deadline = time.time() + 600
    while time.time() < deadline and not list(folder.glob(".submitit/[0-9]*_[0-9]*")):
        time.sleep(0.5)
    assert list(folder.glob(".submitit/[0-9]*_[0-9]*")), "no array was submitted"
    assert not list(folder.glob("seed_*/run_record.json"))  # killed while it runs
    os.killpg(first.pid, signal.SIGKILL)
    first.wait()
    again = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1200)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert "re-attached to the array a stopped driver left" in again.stderr + again.stdout
    arrays = {p.name.split("_")[0] for p in folder.glob(".submitit/[0-9]*_[0-9]*")}
    assert len(arrays) == 1, arrays  # never submitted twice
    assert len(list(folder.glob("seed_*/run_record.json"))) == 2
    assert len(read_evaluations(out)) == 2
