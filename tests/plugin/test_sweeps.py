"""Real sweeps of the tiny app through Hydra: basic launcher (batch) and submitit local (async),
plugin discovery, invalid spaces before any job, dry run, and kill -9 then resume."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

APP = Path(__file__).resolve().parent / "app" / "app.py"


def _sweep(
    sweep_dir: Path,
    *overrides: str,
    wait: bool = True,
    timeout: float = 300,
    pipe: bool = False,
    env: dict[str, str] | None = None,
):
    """Run the app's sweep; `wait=False`: the running process (its output piped if `pipe`)."""
    env = {**os.environ, "SWEEP_DIR": str(sweep_dir), "HYDRA_FULL_ERROR": "1", **(env or {})}
    cmd = [sys.executable, str(APP), "-m", *overrides]
    if not wait:
        out = subprocess.PIPE if pipe else subprocess.DEVNULL
        return subprocess.Popen(cmd, env=env, stdout=out, stderr=out, text=True)
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)


def _wait_until(condition, timeout: float = 120, poll: float = 0.05) -> None:
    """Poll `condition()` until it holds or `timeout` seconds pass (the assertions follow)."""
    deadline = time.time() + timeout
    while time.time() < deadline and not condition():
        time.sleep(poll)


def _kill_when(proc, condition) -> None:
    """SIGKILL `proc` (a driver) once `condition()` holds."""
    _wait_until(condition)
    proc.send_signal(signal.SIGKILL)
    proc.wait()


def _trials(sweep_dir: Path):
    return [json.loads(line) for line in (sweep_dir / "trials.jsonl").read_text().splitlines()]


def _key(trials):
    return [(t["trial_id"], t["config"], t["budget"], t["value"], t["status"]) for t in trials]


def test_plugins_are_discoverable():
    code = (
        "from hydra.core.plugins import Plugins; from hydra.plugins.sweeper import Sweeper; "
        "print([p.__name__ for p in Plugins.instance().discover(Sweeper)])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "DEHBSweeper" in out.stdout and "RandomSweeper" in out.stdout


def test_sweeper_has_no_project_imports():
    root = Path(__file__).resolve().parents[2] / "launchers" / "hydra_plugins"
    for path in root.rglob("*.py"):
        text = path.read_text()
        assert (
            "import hpo_rs" not in text
            and "from hpo_rs" not in text
            and "from analysis" not in text
        ), path


def test_nothing_outside_the_sweeper_imports_its_private_modules():
    # the plugin ships as its own distribution: others use `api` (or `files`), never `_*`
    root = Path(__file__).resolve().parents[2]
    plugin = root / "launchers" / "hydra_plugins"
    outside = [
        path
        for folder in ("launchers", "hpo_rs", "analysis", "tests")
        for path in (root / folder).rglob("*.py")
        if not path.is_relative_to(plugin) and not path.is_relative_to(root / "tests" / "plugin")
    ]
    assert len(outside) > 50  # the walk found the project
    private = [
        f"{path.relative_to(root)}:{n}"
        for path in outside
        for n, line in enumerate(path.read_text().splitlines(), start=1)
        if "hydra_plugins.hpo_rs_sweeper._" in line
    ]
    assert private == [], "use hydra_plugins.hpo_rs_sweeper.api: " + ", ".join(private)


@pytest.mark.slow
def test_basic_launcher_sweep_writes_every_output(tmp_path):
    out = _sweep(tmp_path / "s", "hydra/launcher=basic")
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(tmp_path / "s")
    assert len(trials) == 13 + 4 + 3 and all(t["status"] == "ok" for t in trials)
    for name in (
        "multirun.yaml",
        "trials.jsonl",
        "incumbent.jsonl",
        "optimization_results.yaml",
        "final_config.yaml",
        "fidelity_schedule.yaml",
        "search_space.json",
        "sweeper_events.jsonl",
    ):
        assert (tmp_path / "s" / name).is_file(), name
    space = json.loads((tmp_path / "s" / "search_space.json").read_text())
    assert [(h["name"], h["lower"], h["upper"]) for h in space["hyperparameters"]] == [
        ("x", -5.0, 10.0),
        ("y", 0.0, 15.0),
    ]
    assert all(  # relative to the sweep dir, so a moved sweep keeps its links
        not Path(d).is_absolute() and (tmp_path / "s" / d / ".hydra" / "overrides.yaml").is_file()
        for t in trials
        for d in t["job_dirs"]
    )
    best = min((t for t in trials if t["budget"] == 90), key=lambda t: t["value"])
    final = (tmp_path / "s" / "final_config.yaml").read_text()
    assert f"x: {best['config']['x']}" in final and "budget: 90" in final
    # the same sweep seed gives the same trials
    again = _sweep(tmp_path / "t", "hydra/launcher=basic")
    assert again.returncode == 0 and _key(_trials(tmp_path / "t")) == _key(trials)


@pytest.mark.slow
def test_submitit_local_async_sweep_matches_batch_on_one_worker(tmp_path):
    common = (
        "hydra.sweeper.limits.brackets=1",
        "hydra.sweeper.n_workers=1",
        "hydra.sweeper.seeds.values=[1]",
    )
    a = _sweep(
        tmp_path / "async",
        "hydra/launcher=submitit_local",
        f"hydra.launcher.submitit_folder={tmp_path}/async/.submitit/%j",
        *common,
    )
    assert a.returncode == 0, a.stdout[-2000:] + a.stderr[-3000:]
    b = _sweep(tmp_path / "batch", "hydra/launcher=basic", *common)
    assert b.returncode == 0, b.stderr[-3000:]
    assert _key(_trials(tmp_path / "async")) == _key(_trials(tmp_path / "batch"))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("launcher", "job"),
    [
        ("basic", 0),
        ("basic", 8),
        ("basic", 11),
        ("basic", 12),
        ("submitit_local", 8),
        ("submitit_local", 12),
    ],
)
def test_a_failing_job_anywhere_is_retried_then_recorded(tmp_path, launcher, job):
    # one seed: job 8 is the last of rung 0, 11 the last of rung 1, 12 the bracket's last job
    extra = (
        [f"hydra.launcher.submitit_folder={tmp_path}/s/.submitit/%j"] if launcher != "basic" else []
    )
    out = _sweep(
        tmp_path / "s",
        f"hydra/launcher={launcher}",
        *extra,
        "hydra.sweeper.limits.brackets=1",
        "hydra.sweeper.seeds.values=[1]",
        f"fail_jobs=[{job}]",
        "hydra.sweeper.failure.max_retries=1",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(tmp_path / "s")
    assert len(trials) == 13 and all(t["status"] == "ok" for t in trials)
    retried = [t for t in trials if t["retries"]]
    assert len(retried) == 1 and f"injected failure in job {job}" in retried[0]["errors"][0]
    assert sorted(n for t in trials for n in t["job_nums"]) == sorted(set(range(14)) - {job})


@pytest.mark.slow
def test_permanent_failures_abort_past_the_rate_with_the_basic_launcher(tmp_path):
    out = _sweep(
        tmp_path / "s",
        "hydra/launcher=basic",
        "fail_above=-1.0",
        "hydra.sweeper.failure.max_retries=0",
    )
    assert out.returncode != 0
    assert "sweep aborted" in out.stderr and "x=" in out.stderr and "above -1.0" in out.stderr


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("hydra.sweeper.params.x='interval(5.0, 1.0)'", "`x`: lower bound 5.0 > upper bound 1.0"),
        (
            "hydra.sweeper.params.x='tag(log, interval(0.0, 1.0))'",
            "`x`: a log scale needs a lower bound > 0",
        ),
        (
            "+hydra.sweeper.params.nope='interval(0.0, 1.0)'",
            "`nope`: no such key in the composed config",
        ),
        ("hydra.sweeper.params.x='choice()'", "`x`"),
        ("hydra.sweeper.params.x='interval(0.0, inf)'", "`x`: bounds must be finite numbers"),
        ("hydra.sweeper.params.x='interval(nan, 1.0)'", "`x`: bounds must be finite numbers"),
        (
            "hydra.sweeper.incumbent=best",
            "`hydra.sweeper.incumbent` is 'best'; allowed: full_budget, any_fidelity",
        ),
        ("hydra.sweeper.seeds.values=[]", "`hydra.sweeper.seeds.values` is empty"),
        ("hydra.sweeper.seeds.values=[1,1]", "[1, 1] repeats a seed"),
        (
            "hydra.sweeper.limits.brackets=0",
            "`hydra.sweeper.limits.brackets` is 0; it must be >= 1",
        ),
        ("hydra.sweeper.limits.n_trials=-1", "`hydra.sweeper.limits.n_trials` is -1"),
        ("hydra.sweeper.limits.wall_time_s=-5", "`hydra.sweeper.limits.wall_time_s` is -5"),
        ("hydra.sweeper.limits.env_steps=5", "(5) is less than one trial at the lowest budget"),
        ("hydra.sweeper.de.crossover_prob=2.0", "`hydra.sweeper.de.crossover_prob` is 2.0"),
        ("hydra.sweeper.de.mutation_factor=-3", "`hydra.sweeper.de.mutation_factor` is -3"),
        ("hydra.sweeper.failure.max_retries=-1", "`hydra.sweeper.failure.max_retries` is -1"),
        ("hydra.sweeper.poll_interval_s=-1", "`hydra.sweeper.poll_interval_s` is -1"),
        ("hydra.sweeper.poll_interval_s=1000000", "it must be <= 60"),
        ("hydra.sweeper.failure.failed_value=nan", "it must be a finite number"),
        ("hydra.sweeper.failure.failed_value=inf", "it must be a finite number"),
        ("hydra.sweeper.failure.failed_value=-inf", "it must be a finite number"),
        ("x=1.0", "`x` is in the search space, so its fixed value 'x=1.0' would be ignored"),
    ],
)
def test_invalid_spaces_fail_before_any_job(tmp_path, override, message):
    out = _sweep(tmp_path / "s", "hydra/launcher=basic", override)
    assert out.returncode != 0 and message in out.stderr
    assert not (tmp_path / "s" / "sweeper_events.jsonl").exists()
    assert not (tmp_path / "s" / "0").exists()


@pytest.mark.parametrize(
    ("override", "key", "allowed"),
    [
        ("x=interval(1.0, 2.0)", "x", lambda v: 1.0 <= v <= 2.0),
        (
            "sleep_per_budget=tag(log, interval(1e-7, 1e-6))",
            "sleep_per_budget",
            lambda v: 1e-7 <= v <= 1e-6,
        ),
        ("sleep_noise=choice(0.0, 0.001)", "sleep_noise", lambda v: v in (0.0, 0.001)),
        ("sleep_noise=0.0,0.001", "sleep_noise", lambda v: v in (0.0, 0.001)),
        ("sleep_noise=range(0, 2)", "sleep_noise", lambda v: v in (0, 1)),
        ("sleep_noise=int(interval(0, 3))", "sleep_noise", lambda v: v in (0, 1, 2, 3)),
    ],
)
def test_command_line_sweep_overrides_join_the_space(tmp_path, override, key, allowed):
    out = _sweep(
        tmp_path / "s", "hydra/launcher=basic", "hydra.sweeper.limits.brackets=1", override
    )
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(tmp_path / "s")
    assert len(trials) == 13 and all(allowed(t["config"][key]) for t in trials)
    assert len({t["config"][key] for t in trials}) > 1  # searched, not fixed


def test_a_conditional_space_sends_a_parameter_only_where_it_is_active(tmp_path):
    """`z` is active only with mode b: the other jobs never get it (the app fails if they do),
    and every trial's configuration holds exactly its active parameters."""
    sweep_dir = tmp_path / "s"
    out = _sweep(
        sweep_dir,
        "hydra/launcher=basic",
        "hydra.sweeper.limits.brackets=2",
        "mode=choice(a, b)",  # a command-line sweep joins the space
        "+hydra.sweeper.params.z={type: float, lower: 0.5, upper: 1.0, when: {mode: [b]}}",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(sweep_dir)
    assert trials and all(t["status"] == "ok" for t in trials)
    by_mode = {m: [t for t in trials if t["config"]["mode"] == m] for m in ("a", "b")}
    assert by_mode["a"] and by_mode["b"]
    assert all("z" not in t["config"] for t in by_mode["a"])
    assert all(0.5 <= t["config"]["z"] <= 1.0 for t in by_mode["b"])
    for trial in trials:  # what each job was launched with
        for job in trial["job_nums"]:
            overrides = (sweep_dir / str(job) / ".hydra" / "overrides.yaml").read_text()
            assert ("z=" in overrides) == (trial["config"]["mode"] == "b"), overrides


def test_dry_run_plans_without_launching(tmp_path):
    out = _sweep(
        tmp_path / "s",
        "hydra.sweeper.dry_run=true",
        "hydra.sweeper.limits.brackets=50",
        "hydra.sweeper.fidelity.max=1000000",
        "hydra.sweeper.fidelity.quantum=1024",
    )
    assert out.returncode == 0, out.stderr[-2000:]
    plan = (tmp_path / "s" / "fidelity_schedule.yaml").read_text()
    assert "total_full_budget_equivalents: 133.0" in plan and "- 111616" in plan
    assert "env steps with 2 seed(s)" in out.stdout + out.stderr
    assert not (tmp_path / "s" / "0").exists()


def test_a_dry_run_into_a_live_or_finished_sweep_writes_nothing_there(tmp_path):
    sweep_dir = tmp_path / "s"
    done = _sweep(sweep_dir, "hydra/launcher=basic", "hydra.sweeper.limits.n_trials=2")
    assert done.returncode == 0, done.stderr[-2000:]
    before = {p: p.read_bytes() for p in sweep_dir.iterdir() if p.is_file()}
    out = _sweep(
        sweep_dir, "hydra/launcher=basic", "hydra.sweeper.dry_run=true", "hydra.sweeper.seed=9"
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "holds a sweep" in out.stdout + out.stderr
    after = {p: p.read_bytes() for p in sweep_dir.iterdir() if p.is_file()}
    assert after == before  # multirun.yaml and fidelity_schedule.yaml are the sweep's own


@pytest.mark.slow
@pytest.mark.parametrize("kill_after_events", [5, 23, 61])
def test_kill_minus_nine_then_resume_equals_an_uninterrupted_run(tmp_path, kill_after_events):
    common = (
        "hydra/launcher=basic",
        "hydra.sweeper.n_workers=1",
        "hydra.sweeper.limits.brackets=2",
        "sleep_per_budget=0.001",
    )
    reference = _sweep(tmp_path / "ref", *common)
    assert reference.returncode == 0, reference.stderr[-2000:]
    events = tmp_path / "s" / "sweeper_events.jsonl"
    _kill_when(
        _sweep(tmp_path / "s", *common, wait=False),
        lambda: events.exists() and len(events.read_text().splitlines()) >= kill_after_events,
    )
    assert len(events.read_text().splitlines()) < 2 * 17 * 3  # it was killed mid-sweep
    resumed = _sweep(tmp_path / "s", *common, "hydra.sweeper.resume=true")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert _key(_trials(tmp_path / "s")) == _key(_trials(tmp_path / "ref"))
    ref_inc = [
        (i["trial_id"], i["value"])
        for i in map(json.loads, (tmp_path / "ref" / "incumbent.jsonl").read_text().splitlines())
    ]
    inc = [
        (i["trial_id"], i["value"])
        for i in map(json.loads, (tmp_path / "s" / "incumbent.jsonl").read_text().splitlines())
    ]
    assert inc == ref_inc
    job_nums = sorted(n for t in _trials(tmp_path / "s") for n in t["job_nums"])
    assert len(job_nums) == len(set(job_nums))  # job numbers continue, never reused


@pytest.mark.slow
def test_one_driver_per_sweep_and_a_dead_drivers_lock_is_taken_over(tmp_path):
    common = ("hydra/launcher=basic", "hydra.sweeper.limits.brackets=1", "sleep_per_budget=0.01")
    first = _sweep(tmp_path / "s", *common, wait=False)
    lock, events = tmp_path / "s" / ".lock", tmp_path / "s" / "sweeper_events.jsonl"
    _wait_until(lambda: events.exists() and bool(lock.read_text().strip()), timeout=60)
    second = _sweep(tmp_path / "s", *common, "hydra.sweeper.resume=true")
    assert second.returncode != 0
    assert f"is in use by another driver (pid {first.pid} on" in second.stderr
    assert first.poll() is None  # the refused driver did not disturb the live one
    lock.unlink()  # "a stale-looking lock file": the folder itself stays locked
    fourth = _sweep(tmp_path / "s", *common, "hydra.sweeper.resume=true")
    assert fourth.returncode != 0
    assert "is in use by another driver (one whose lock file was deleted)" in fourth.stderr
    assert first.poll() is None
    first.send_signal(signal.SIGKILL)
    first.wait()
    third = _sweep(tmp_path / "s", *common, "hydra.sweeper.resume=true")
    assert third.returncode == 0, third.stderr[-3000:]
    assert len(_trials(tmp_path / "s")) == 13 and lock.read_text() == ""


@pytest.mark.slow
def test_a_killed_local_job_and_a_nan_return_are_failed_trials(tmp_path):
    """submitit_local, no cluster: job 1 hangs until the test kills its process, job 2
    returns NaN through Hydra; both trials are recorded failed and the sweep completes."""
    proc = _sweep(
        tmp_path / "s",
        "hydra/launcher=submitit_local",
        "hydra.sweeper.limits.brackets=1",
        "hydra.sweeper.failure.max_retries=0",
        "hydra.sweeper.failure.max_failure_rate=1.0",
        "hang_jobs=[1]",
        "nan_jobs=[2]",
        wait=False,
    )
    marker = tmp_path / "s" / "hang_1.id"
    _wait_until(lambda: marker.exists() and bool(marker.read_text()), poll=0.1)
    os.kill(int(marker.read_text()), signal.SIGKILL)
    assert proc.wait(timeout=300) == 0
    trials = _trials(tmp_path / "s")
    assert len(trials) == 13
    failed = {t["trial_id"]: t for t in trials if t["status"] == "failed"}
    assert set(failed) == {0, 1}  # jobs 1 and 2: the second seed of trial 0, the first of 1
    assert any("non-finite" in e for e in failed[1]["errors"])
    # the killed job's error is recorded on one line, with the state submitit saw
    (killed,) = failed[0]["errors"]
    assert "has not produced any output (state: " in killed and "\n" not in killed, killed


def _alive(pid: int) -> bool:
    try:
        return not Path(f"/proc/{pid}/stat").read_text().split(") ", 1)[1].startswith("Z")
    except FileNotFoundError:
        return False


def _start_with_two_hanging_jobs(sweep_dir: Path, pipe: bool = False, poll_s: float = 0.05):
    """A submitit-local sweep whose first two jobs hang; returns it and their task pids."""
    common = (
        "hydra/launcher=submitit_local",
        "hydra.sweeper.limits.brackets=1",
        f"hydra.sweeper.poll_interval_s={poll_s}",
    )
    proc = _sweep(sweep_dir, *common, "hang_jobs=[0,1]", wait=False, pipe=pipe)
    markers = [sweep_dir / f"hang_{n}.id" for n in (0, 1)]
    _wait_until(lambda: all(m.exists() and m.read_text() for m in markers), poll=0.1)
    return proc, [int(m.read_text()) for m in markers], common


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_driver_and_its_local_jobs_then_resume_finishes(tmp_path, sig):
    sweep_dir = tmp_path / "s"
    proc, pids, common = _start_with_two_hanging_jobs(sweep_dir, pipe=True)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode != 0
    assert f"stopped by {sig.name}" in stderr and "2 job(s) in flight cancelled" in stderr
    assert proc.returncode == 130 and "Traceback" not in stderr  # one message, no dump
    assert f"hydra.sweeper.resume=true hydra.sweep.dir={sweep_dir}" in stdout
    _wait_until(lambda: not any(map(_alive, pids)), timeout=30, poll=0.1)
    assert not any(map(_alive, pids))  # no job process outlives its driver
    events = [json.loads(x) for x in (sweep_dir / "sweeper_events.jsonl").read_text().splitlines()]
    assert events[-1]["type"] == "stop" and events[-1]["reason"] == sig.name
    resumed = _sweep(sweep_dir, *common, "hang_jobs=[0,1]", "hydra.sweeper.resume=true")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    trials = _trials(sweep_dir)
    assert len(trials) == 13 and all(t["status"] == "ok" for t in trials)


@pytest.mark.slow
def test_a_stop_ends_a_long_wait_at_once_and_a_second_one_ends_the_step_in_one_line(tmp_path):
    # a poll interval of 60 s: the driver waits between polls; the stop must not wait it out
    proc, _, _ = _start_with_two_hanging_jobs(tmp_path / "s", pipe=True, poll_s=60)
    time.sleep(1.0)  # inside the wait by now
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=30)  # far less than the 60 s it waited
    assert proc.returncode == 130
    assert stderr.strip().splitlines()[-1].startswith("stopped by SIGTERM with 0 trials")
    assert "Traceback" not in stderr
    # basic launcher: the job runs in the driver; a second signal ends it mid-job, one line
    basic = ("hydra/launcher=basic", "hydra.sweeper.limits.brackets=1", "sleep_per_budget=0.05")
    proc = _sweep(tmp_path / "b", *basic, wait=False, pipe=True)
    events = tmp_path / "b" / "sweeper_events.jsonl"
    _wait_until(lambda: events.exists() and "submit" in events.read_text())
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1].startswith("stopped at once by a second SIGTERM")
    resumed = _sweep(tmp_path / "b", *basic, "hydra.sweeper.resume=true")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert len(_trials(tmp_path / "b")) == 13


@pytest.mark.slow
def test_a_local_job_whose_controller_dies_has_its_task_stopped_and_is_retried(tmp_path):
    # the controller killed alone (OOM killer, a stray kill): its task would train on as an
    # orphan beside the retry and past the sweep's end
    sweep_dir = tmp_path / "s"
    common = (
        "hydra/launcher=submitit_local",
        "hydra.sweeper.limits.brackets=1",
        "hydra.sweeper.failure.max_retries=1",
    )
    proc = _sweep(sweep_dir, *common, "hang_jobs=[0]", wait=False)
    marker = sweep_dir / "hang_0.id"
    _wait_until(lambda: marker.exists() and bool(marker.read_text()), poll=0.1)
    task = int(marker.read_text())
    events = [json.loads(x) for x in (sweep_dir / "sweeper_events.jsonl").read_text().splitlines()]
    (controller,) = [
        int(e["job_id"]) for e in events if e["type"] == "submit" and e["job_num"] == 0
    ]
    os.kill(controller, signal.SIGKILL)
    assert proc.wait(timeout=300) == 0
    _wait_until(lambda: not _alive(task), timeout=30, poll=0.1)
    assert not _alive(task)  # the orphan was stopped
    trials = _trials(sweep_dir)
    assert len(trials) == 13 and all(t["status"] == "ok" for t in trials)
    assert sum(t["retries"] for t in trials) == 1  # job 0 ran again as a new job


@pytest.mark.slow
def test_jobs_left_running_by_a_killed_driver_are_stopped_on_resume(tmp_path):
    sweep_dir = tmp_path / "s"
    proc, pids, common = _start_with_two_hanging_jobs(sweep_dir)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert all(map(_alive, pids))  # orphans: they would run beside their resubmitted copies
    resumed = _sweep(sweep_dir, *common, "hang_jobs=[0,1]", "hydra.sweeper.resume=true")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert not any(map(_alive, pids))
    assert "left running by a killed driver" in resumed.stdout + resumed.stderr
    assert len(_trials(sweep_dir)) == 13


@pytest.mark.slow
def test_a_timed_out_local_job_is_a_failed_trial_never_requeued(tmp_path):
    """submitit_local with a 1-minute limit: job 0 hangs, is stopped at its limit (never
    requeued: a training is not checkpointed), and its trial is recorded failed."""
    out = _sweep(
        tmp_path / "s",
        "hydra/launcher=submitit_local",
        "hydra.launcher.timeout_min=1",
        "hydra.sweeper.limits.brackets=1",
        "hydra.sweeper.failure.max_retries=0",
        "hydra.sweeper.failure.max_failure_rate=1.0",
        "hang_jobs=[0]",
        timeout=400,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(tmp_path / "s")
    failed = [t for t in trials if t["status"] == "failed"]
    assert len(trials) == 13 and [t["trial_id"] for t in failed] == [0]
    assert len(failed[0]["job_ids"]) == 2  # its two seeds, each one job: nothing requeued
    logs = list((tmp_path / "s" / ".submitit").glob(f"{failed[0]['job_ids'][0]}*/*_log.err"))
    assert logs and "Requeued" not in logs[0].read_text()


@pytest.mark.slow
def test_async_jobs_in_flight_at_a_kill_are_reattached_or_rerun_to_the_same_trials(tmp_path):
    """submitit_local, 2 workers: kill -9 the driver while jobs run, resume, and get the
    uninterrupted run's trials, each (trial, seed) with exactly one finished job."""
    common = (
        "hydra/launcher=submitit_local",
        "hydra.sweeper.n_workers=2",
        "hydra.sweeper.limits.brackets=1",
        "sleep_per_budget=0.02",
    )
    reference = _sweep(tmp_path / "ref", *common)
    assert reference.returncode == 0, reference.stderr[-2000:]
    events = tmp_path / "s" / "sweeper_events.jsonl"
    _kill_when(
        _sweep(tmp_path / "s", *common, wait=False),
        lambda: events.exists() and events.read_text().count('"tell"') >= 3,
    )
    before = [json.loads(x) for x in events.read_text().splitlines() if x.endswith("}")]
    in_flight = {(e["trial_id"], e["run"]): e["job_id"] for e in before if e["type"] == "submit"}
    for e in before:
        if e["type"] in ("result", "reserve"):
            in_flight.pop((e["trial_id"], e["run"]), None)
    resumed = _sweep(tmp_path / "s", *common, "hydra.sweeper.resume=true")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    trials = _trials(tmp_path / "s")
    ref = _trials(tmp_path / "ref")
    same = lambda ts: sorted((t["config"]["x"], t["budget"], t["value"]) for t in ts)  # noqa: E731
    assert same(trials) == same(ref)
    assert all(len(t["job_ids"]) == len(t["seed_values"]) == 2 for t in trials)
    # each job in flight at the kill: said re-attached or run again, and the journal agrees
    after = [json.loads(x) for x in events.read_text().splitlines()][len(before) :]
    assert in_flight, "the kill found no job in flight"
    for (trial_id, run), job_id in in_flight.items():
        pattern = rf"job {job_id} \(trial {trial_id}, seed \d+\), in flight when the last driver"
        said = re.findall(pattern + r" ended: (re-attached|run again)", resumed.stdout)
        assert len(said) == 1, resumed.stdout[-3000:]
        mine = [e for e in after if (e.get("trial_id"), e.get("run")) == (trial_id, run)]
        results = [e for e in mine if e["type"] == "result"]
        resubmits = [e for e in mine if e["type"] == "submit"]
        if said[0] == "re-attached":  # it finished while no driver watched: its result is used
            assert not resubmits and results and results[0]["job_dir"]
        else:  # still running under the dead driver: stopped, and run again as a new job
            assert len(resubmits) == 1 and resubmits[0]["job_id"] != job_id


def test_resume_without_a_journal_is_an_error_naming_the_folder(tmp_path):
    out = _sweep(tmp_path / "s", "hydra/launcher=basic", "hydra.sweeper.resume=true")
    assert out.returncode != 0
    assert f"hydra.sweeper.resume=true, but {tmp_path / 's'} holds no sweep" in out.stderr
    assert not (tmp_path / "s" / "0").exists()


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ("hydra.sweeper.seeds.values=[1,2,3]", "seeds"),
        ("sleep_noise=0.1", "sleep_noise"),  # a fixed override: compared by its meaning
        ("maximize=true", "maximize"),
        ("hydra.sweeper.direction=maximize", "direction"),
        ("hydra.sweeper.params.x='interval(0.0, 1.0)'", "space"),
    ],
)
def test_a_resume_with_other_settings_is_refused_and_changes_nothing(tmp_path, change, key):
    common = ("hydra/launcher=basic", "hydra.sweeper.limits.brackets=1")
    assert _sweep(tmp_path / "s", *common).returncode == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / "s").iterdir() if p.is_file()}
    out = _sweep(tmp_path / "s", *common, change, "hydra.sweeper.resume=true")
    assert out.returncode != 0 and "resume refused" in out.stderr and f"`{key}` was" in out.stderr
    after = {p.name: p.read_bytes() for p in (tmp_path / "s").iterdir() if p.is_file()}
    assert after == before  # multirun.yaml included: it is written after the checks


@pytest.mark.parametrize("journal", ["missing", "emptied"])
def test_a_folder_with_trials_but_no_journal_is_refused(tmp_path, journal):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "trials.jsonl").write_text('{"trial_id": 0}\n')
    if journal == "emptied":
        (tmp_path / "s" / "sweeper_events.jsonl").write_bytes(b"")
    word = {"missing": "missing", "emptied": "empty"}[journal]
    for resume in ("false", "true"):  # neither restarts it from trial 0 over its trials
        out = _sweep(tmp_path / "s", "hydra/launcher=basic", f"hydra.sweeper.resume={resume}")
        assert out.returncode != 0
        assert f"holds trials or job folders but sweeper_events.jsonl is {word}" in (out.stderr)
        assert (tmp_path / "s" / "trials.jsonl").read_text() == '{"trial_id": 0}\n'
        assert not (tmp_path / "s" / "0").exists()


def test_an_edited_task_config_is_refused_on_resume_naming_the_key_unless_accepted(tmp_path):
    conf = tmp_path / "conf"
    conf.mkdir()
    original = (APP.parent / "conf" / "config.yaml").read_text()
    (conf / "config.yaml").write_text(original)
    common = ("-cp", str(conf), "hydra/launcher=basic", "hydra.sweeper.limits.brackets=1")
    first = _sweep(tmp_path / "s", *common, "hydra.sweeper.limits.n_trials=3")
    assert first.returncode == 0, first.stderr[-3000:]
    (conf / "config.yaml").write_text(original.replace("maximize: false", "maximize: true"))
    before = {p.name: p.read_bytes() for p in (tmp_path / "s").iterdir() if p.is_file()}
    out = _sweep(tmp_path / "s", *common, "hydra.sweeper.resume=true")
    assert out.returncode != 0
    assert "the task's config changed" in out.stderr and "`maximize` was False" in out.stderr
    assert "hydra.sweeper.accept_changed_config=true" in out.stderr
    assert {p.name: p.read_bytes() for p in (tmp_path / "s").iterdir() if p.is_file()} == before
    accept = ("hydra.sweeper.resume=true", "hydra.sweeper.accept_changed_config=true")
    accepted = _sweep(tmp_path / "s", *common, *accept)
    assert accepted.returncode == 0, accepted.stderr[-3000:]
    headers = [
        json.loads(line)
        for line in (tmp_path / "s" / "sweeper_events.jsonl").read_text().splitlines()
        if json.loads(line)["type"] == "header"
    ]
    assert [h["sweep"]["task_config"]["maximize"] for h in headers] == [False, True]
    # the accepted config is the sweep's from then on: resumed again, nothing to accept
    again = _sweep(tmp_path / "s", *common, "hydra.sweeper.resume=true")
    assert again.returncode == 0, again.stderr[-3000:]


def test_fixed_overrides_are_compared_by_meaning_on_resume(tmp_path):
    common = ("hydra/launcher=basic", "hydra.sweeper.limits.brackets=1")
    first = _sweep(tmp_path / "s", *common, "sleep_noise=0.0", "sleep_per_budget=0", "reject=null")
    assert first.returncode == 0, first.stderr[-3000:]
    # reordered, one that equals the default dropped, 0 for 0.0: the same task
    resume = ("reject=null", "sleep_per_budget=0.0", "hydra.sweeper.resume=true")
    out = _sweep(tmp_path / "s", *common, *resume)
    assert out.returncode == 0, out.stderr[-3000:]


def test_the_tasks_own_check_runs_once_before_any_job(tmp_path):
    common = ("hydra/launcher=basic", "hydra.sweeper.limits.brackets=1")
    out = _sweep(tmp_path / "s", *common, "hydra.sweeper.validate_task=app:check", "reject=1")
    assert out.returncode != 0
    assert "`reject` is 1; this task accepts only null" in out.stderr
    assert "raised by hydra.sweeper.validate_task=app:check" in out.stderr
    assert not (tmp_path / "s" / "sweeper_events.jsonl").exists()
    assert not (tmp_path / "s" / "0").exists()
    fine = _sweep(tmp_path / "t", *common, "hydra.sweeper.validate_task=app:check")
    assert fine.returncode == 0, fine.stderr[-3000:]
    missing = _sweep(tmp_path / "u", *common, "hydra.sweeper.validate_task=app:nothing")
    assert "`hydra.sweeper.validate_task`: cannot import 'app:nothing'" in missing.stderr


def test_a_resume_may_extend_the_limits(tmp_path):
    assert (
        _sweep(tmp_path / "s", "hydra/launcher=basic", "hydra.sweeper.limits.brackets=1").returncode
        == 0
    )
    more = _sweep(
        tmp_path / "s",
        "hydra/launcher=basic",
        "hydra.sweeper.limits.brackets=2",
        "hydra.sweeper.resume=true",
    )
    assert more.returncode == 0, more.stderr[-3000:]
    assert len(_trials(tmp_path / "s")) == 13 + 4


def test_a_warm_started_sweep_asks_the_earlier_best_first_and_resumes_exactly(tmp_path):
    common = ("hydra/launcher=basic", "hydra.sweeper.limits.brackets=1")
    assert _sweep(tmp_path / "a", *common, "hydra.sweeper.seed=3").returncode == 0
    earlier = _trials(tmp_path / "a")
    best = min((t for t in earlier if t["budget"] == 90), key=lambda t: t["fitness"])
    warm = f"hydra.sweeper.warm_start=[{tmp_path / 'a'}]"
    out = _sweep(tmp_path / "b", *common, warm)
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(tmp_path / "b")
    first = min(trials, key=lambda t: t["trial_id"])
    assert first["origin"] == "warm_start" and first["config"] == pytest.approx(best["config"])
    assert sum(t["origin"] == "warm_start" for t in trials) == 9  # the first rung's 9 slots
    # the configurations are in the journal header: a resume replays them exactly, even after
    # the source is gone, and one given other sources is refused
    shutil.rmtree(tmp_path / "a")
    other = tmp_path / "other.yaml"
    other.write_text("- {x: 1.0, y: 2.0}\n")
    refused = _sweep(
        tmp_path / "b", *common, f"hydra.sweeper.warm_start=[{other}]", "hydra.sweeper.resume=true"
    )
    assert refused.returncode != 0 and "resume refused: `warm_start" in refused.stderr
    more = _sweep(
        tmp_path / "b",
        "hydra/launcher=basic",
        "hydra.sweeper.limits.brackets=2",
        warm,
        "hydra.sweeper.resume=true",
    )
    assert more.returncode == 0, more.stderr[-3000:]
    assert len(_trials(tmp_path / "b")) == 13 + 4
    mismatch = tmp_path / "mismatch.yaml"
    mismatch.write_text("- {x: 1.0, y: 2.0, z: 0.5}\n")
    out = _sweep(tmp_path / "c", *common, f"hydra.sweeper.warm_start=[{mismatch}]")
    assert out.returncode != 0 and "parameter `z` is not in this sweep's search space" in out.stderr
    assert not (tmp_path / "c" / "sweeper_events.jsonl").exists()


def test_refuses_to_overwrite_a_sweep_without_resume(tmp_path):
    first = _sweep(
        tmp_path / "s",
        "hydra/launcher=basic",
        "hydra.sweeper.limits.brackets=1",
        "hydra.sweeper.seeds.values=[1]",
    )
    assert first.returncode == 0
    again = _sweep(tmp_path / "s", "hydra/launcher=basic", "hydra.sweeper.limits.brackets=1")
    assert again.returncode != 0 and "hydra.sweeper.resume=true" in again.stderr


@pytest.mark.slow
def test_a_full_disk_stops_the_driver_with_a_clear_word_and_resume_loses_nothing(tmp_path):
    small = tmp_path / "small"
    small.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=120k", "tmpfs", str(small)],
        capture_output=True,
        text=True,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {mounted.stderr.strip()}")
    try:
        common = ("hydra/launcher=basic", "hydra.sweeper.limits.brackets=1")
        full = _sweep(small / "s", *common)
        assert full.returncode != 0
        assert f"no space left on the device of {small / 's'}" in full.stderr
        assert "continue with hydra.sweeper.resume=true" in full.stderr
        subprocess.run(["mount", "-o", "remount,size=16m", str(small)], check=True)
        resumed = _sweep(small / "s", *common, "hydra.sweeper.resume=true")
        assert resumed.returncode == 0, resumed.stderr[-3000:]
        reference = _sweep(tmp_path / "ref", *common)
        assert reference.returncode == 0
        assert _key(_trials(small / "s")) == _key(_trials(tmp_path / "ref"))
    finally:
        subprocess.run(["umount", "-l", str(small)], check=False)
