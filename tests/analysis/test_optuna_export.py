"""A real sweep exported as an Optuna study: loaded back with Optuna, followed live, and shown
by a locally started optuna-dashboard in headless Chromium."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import helpers_browser
import pytest
from helpers_tidy import run_analysis

optuna = pytest.importorskip("optuna")  # the `optuna` extra, in make install's default set

ROOT = Path(__file__).resolve().parents[2]
APP = ROOT / "tests" / "plugin" / "app" / "app.py"  # the sweeper tests' tiny task
SWEEP = (
    "hydra/launcher=basic",
    "hydra.sweeper.limits.brackets=1",
    "fail_jobs=[4]",  # trial 2 fails: a FAIL trial in the study
    "hydra.sweeper.failure.max_retries=0",
    "hydra.sweeper.failure.max_failure_rate=1.0",
)


def _sweep(sweep_dir: Path, *overrides: str, wait: bool = True):
    env = {**os.environ, "SWEEP_DIR": str(sweep_dir)}
    cmd = [sys.executable, str(APP), "-m", *overrides]
    if not wait:
        return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def _trials(sweep_dir: Path):
    return [json.loads(x) for x in (sweep_dir / "trials.jsonl").read_text().splitlines()]


def test_a_sweep_exports_as_a_study_with_every_trial_its_parameters_and_values(tmp_path):
    _sweep(tmp_path / "s", *SWEEP)
    storage = f"sqlite:///{tmp_path / 'sweep.db'}"
    out = run_analysis("optuna", str(tmp_path / "s"), "--storage", storage)
    assert out.returncode == 0, out.stderr[-2000:]
    study = optuna.load_study(study_name="s", storage=storage)
    trials, records = study.get_trials(), _trials(tmp_path / "s")
    assert len(trials) == len(records) == 13
    by_id = {t.user_attrs["hpo_rs_trial_id"]: t for t in trials}
    for record in records:
        trial = by_id[record["trial_id"]]
        assert trial.params == record["config"]
        assert trial.user_attrs["budget"] == record["budget"]
        assert trial.user_attrs["seed_values"] == record["seed_values"]
        if record["status"] == "ok":
            assert trial.state == optuna.trial.TrialState.COMPLETE
            assert trial.value == record["value"]
            assert trial.intermediate_values == {record["budget"]: record["value"]}
        else:
            assert trial.state == optuna.trial.TrialState.FAIL and trial.user_attrs["errors"]
    assert sum(t.state == optuna.trial.TrialState.FAIL for t in trials) == 1
    x = trials[0].distributions["x"]
    assert (x.low, x.high, x.log) == (-5.0, 10.0, False)  # the sweep's space, not the seen range
    best = min((r for r in records if r["status"] == "ok"), key=lambda r: r["value"])
    assert study.best_value == best["value"] and study.direction.name == "MINIMIZE"
    again = run_analysis("optuna", str(tmp_path / "s"), "--storage", storage)
    assert again.returncode == 0 and "0 trial(s)" in again.stderr + again.stdout
    assert len(optuna.load_study(study_name="s", storage=storage).trials) == 13  # no doubles
    maximised = tmp_path / "m"
    _sweep(maximised, *SWEEP, "maximize=true", "hydra.sweeper.direction=maximize")
    clash = run_analysis("optuna", str(maximised), "--storage", storage, "--study-name", "s")
    assert clash.returncode == 2 and "give another --study-name" in clash.stderr
    nothing = run_analysis("optuna", str(tmp_path), "--storage", storage)
    assert nothing.returncode == 2 and "holds no search_space.json" in nothing.stderr


def test_a_second_sweep_of_the_same_name_is_refused_and_the_first_study_kept(tmp_path):
    """A campaign names every cell's sweeps run_1, run_2, ...: two of them must not mix."""
    first, second = tmp_path / "cellA" / "run_1", tmp_path / "cellB" / "run_1"
    _sweep(first, *SWEEP)
    _sweep(second, *SWEEP, "hydra.sweeper.seed=7")
    storage = f"sqlite:///{tmp_path / 'sweep.db'}"
    assert run_analysis("optuna", str(first), "--storage", storage).returncode == 0
    clash = run_analysis("optuna", str(second), "--storage", storage)
    assert clash.returncode == 2
    assert f"holds the sweep {first.resolve()}, not {second.resolve()}" in clash.stderr
    assert "give another --study-name (nothing was exported)" in clash.stderr
    study = optuna.load_study(study_name="run_1", storage=storage)
    assert len(study.trials) == 13 and study.user_attrs["sweep_dir"] == str(first.resolve())
    named = run_analysis("optuna", str(second), "--storage", storage, "--study-name", "cellB")
    assert named.returncode == 0, named.stderr[-2000:]
    b = optuna.load_study(study_name="cellB", storage=storage)
    assert {t.user_attrs["hpo_rs_trial_id"] for t in b.trials} == {
        r["trial_id"] for r in _trials(second)
    }


def test_a_conditional_sweep_exports_each_trial_with_its_active_parameters(tmp_path):
    sweep = tmp_path / "s"
    _sweep(
        sweep,
        "hydra/launcher=basic",
        "hydra.sweeper.limits.brackets=2",
        "mode=choice(a, b)",
        "+hydra.sweeper.params.z={type: float, lower: 0.5, upper: 1.0, when: {mode: [b]}}",
    )
    storage = f"sqlite:///{tmp_path / 'sweep.db'}"
    out = run_analysis("optuna", str(sweep), "--storage", storage)
    assert out.returncode == 0, out.stderr[-2000:]
    trials = optuna.load_study(study_name="s", storage=storage).trials
    assert len(trials) == len(_trials(sweep))
    by_mode = {m: [t for t in trials if t.params["mode"] == m] for m in ("a", "b")}
    assert by_mode["a"] and by_mode["b"]
    assert all("z" not in t.params and "z" not in t.distributions for t in by_mode["a"])
    assert all(t.distributions["z"].low == 0.5 and "z" in t.params for t in by_mode["b"])


def test_follow_keeps_the_export_of_a_live_sweep_current_until_it_stops(tmp_path):
    driver = _sweep(tmp_path / "s", *SWEEP, "sleep_per_budget=0.004", wait=False)
    storage = f"sqlite:///{tmp_path / 'sweep.db'}"
    while not (tmp_path / "s" / "search_space.json").exists():
        time.sleep(0.05)
    export = ["optuna", str(tmp_path / "s"), "--storage", storage, "--follow", "--poll-s", "0.2"]
    follower = subprocess.Popen(
        [sys.executable, "-m", "analysis", *export],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert driver.wait(timeout=300) == 0
    output, _ = follower.communicate(timeout=60)  # it ends by itself once the sweep stopped
    assert follower.returncode == 0, output[-2000:]
    assert output.count("more trial(s)") >= 2  # it exported while the sweep ran, more than once
    assert "the sweep finished: following ends" in output
    assert len(optuna.load_study(study_name="s", storage=storage).trials) == 13


def _follow(sweep_dir: Path, storage: str) -> subprocess.CompletedProcess[str]:
    export = ["optuna", str(sweep_dir), "--storage", storage, "--follow", "--poll-s", "0.2"]
    return subprocess.run(
        [sys.executable, "-m", "analysis", *export],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,  # it must end by itself
    )


def test_follow_ends_when_the_driver_was_killed_and_says_so(tmp_path):
    driver = _sweep(tmp_path / "s", *SWEEP, "sleep_per_budget=0.01", wait=False)
    trials = tmp_path / "s" / "trials.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and not (trials.exists() and trials.read_text().count("\n") >= 2):
        time.sleep(0.05)
    driver.kill()  # SIGKILL: no stop in the journal, the lock file still names the driver
    driver.wait()
    storage = f"sqlite:///{tmp_path / 'sweep.db'}"
    done = _follow(tmp_path / "s", storage)
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"its driver (pid {driver.pid} on" in done.stderr and "is gone: killed" in done.stderr
    exported = optuna.load_study(study_name="s", storage=storage).trials
    assert len(exported) == len(_trials(tmp_path / "s")) >= 2  # what was told, nothing more


def test_follow_ends_when_the_sweep_aborted_on_its_failures_and_says_why(tmp_path):
    env = {**os.environ, "SWEEP_DIR": str(tmp_path / "s")}
    aborting = ["hydra/launcher=basic", "fail_above=-100", "hydra.sweeper.failure.max_retries=0"]
    done = subprocess.run(
        [sys.executable, str(APP), "-m", *aborting], env=env, capture_output=True, text=True
    )
    assert done.returncode != 0 and "sweep aborted: " in done.stderr + done.stdout
    storage = f"sqlite:///{tmp_path / 'sweep.db'}"
    follow = _follow(tmp_path / "s", storage)
    assert follow.returncode == 0, follow.stderr[-2000:]
    assert "the sweep stopped (aborted: " in follow.stderr


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def test_optuna_dashboard_shows_the_exported_study_in_a_browser(tmp_path):
    import matplotlib.image

    chromium = helpers_browser.chromium()
    _sweep(tmp_path / "s", *SWEEP)
    storage = f"sqlite:///{tmp_path / 'sweep.db'}"
    assert run_analysis("optuna", str(tmp_path / "s"), "--storage", storage).returncode == 0
    best = optuna.load_study(study_name="s", storage=storage).best_trial.number
    port = _free_port()
    dashboard = subprocess.Popen(
        [Path(sys.executable).with_name("optuna-dashboard"), storage, "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        url = f"http://127.0.0.1:{port}/dashboard/studies/1"
        deadline = time.time() + 60
        while time.time() < deadline:
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        flags = [chromium, *helpers_browser.FLAGS, "--virtual-time-budget=15000"]
        dom = subprocess.run(
            [*flags, "--dump-dom", url], capture_output=True, text=True, timeout=120
        )
        assert dom.returncode == 0, dom.stderr[-2000:]
        assert f"Best Trial (number={best})" in dom.stdout  # rendered from the study's data
        trials_page = subprocess.run(
            [*flags, "--dump-dom", f"{url}/trials"], capture_output=True, text=True, timeout=120
        )
        assert "Trial 12" in trials_page.stdout  # all 13 trials listed (numbers 0 to 12)
        shot = tmp_path / "dashboard.png"
        subprocess.run(
            [*flags, f"--screenshot={shot}", "--window-size=1280,900", url],
            capture_output=True,
            timeout=120,
            check=True,
        )
        assert matplotlib.image.imread(shot).std() > 0.05  # not a blank page
    finally:
        dashboard.terminate()
        dashboard.wait(timeout=30)
