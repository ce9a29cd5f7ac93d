"""The campaign driver: presets, cell selection, and a real miniature campaign, resumed."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from helpers_campaign import TINY
from omegaconf import OmegaConf

from analysis.io import read_campaign, read_evaluations, read_incumbent_table
from launchers.campaign_plan import CampaignError, Cell, cells, load_preset

ROOT = Path(__file__).resolve().parents[2]


def test_a_scalings_axis_adds_the_implicit_cells_of_brax_sac_only():
    paper = load_preset("paper", ["scalings=[explicit,implicit]"])
    selected = cells(paper)
    implicit = [c for c in selected if c.scaling == "implicit"]
    # Ant and Humanoid SAC (conf/reward_scaling), both objectives, the 4 optimised experiments
    # less multi-objective dehb/rs (not in the paper)
    assert len(selected) == 58 + 14 and len(implicit) == 14
    assert {(c.env, c.algo) for c in implicit} == {("ant", "sac"), ("humanoid", "sac")}
    cell = implicit[0]
    assert cell.label.endswith("/implicit") and cell.folder.endswith("_implicit")
    assert "scaling=implicit" in cell.overrides("paper")
    assert [c.label for c in cells(paper, ["ant/sac/single/dehb/dehb*"])] == [
        "ant/sac/single/dehb/dehb",
        "ant/sac/single/dehb/dehb/implicit",
    ]
    with pytest.raises(CampaignError, match="explicit first"):
        load_preset("paper", ["scalings=[implicit]"])


def test_no_module_outside_analysis_lists_the_tidy_columns():
    """analysis owns the results format: the campaign writes manifest entries, never rows."""
    tidy_only = ("config_json", "code_version", "incumbent_value")
    for path in [*(ROOT / "launchers").rglob("*.py"), *(ROOT / "hpo_rs").rglob("*.py")]:
        text = path.read_text()
        assert not any(f'"{name}"' in text for name in tidy_only), path


def test_a_users_preset_runs_a_generic_env_with_both_algorithms(tmp_path):
    from launchers.campaign_plan import expected_hours

    preset_file = tmp_path / "mine.yaml"
    preset_file.write_text(
        OmegaConf.to_yaml(
            {
                **OmegaConf.to_container(OmegaConf.load(ROOT / "conf/campaign/smoke.yaml")),
                "name": "mine",
                "environments": ["gymnasium", "wipe"],
                "algorithms": ["ppo", "sac"],
                "overrides": ["env.id=Hopper-v5"],
            }
        )
    )
    preset = load_preset(str(preset_file))
    selected = cells(preset)
    # the generic env has no preset, so both algorithms; Wipe keeps the study's SAC only
    assert sorted(c.label for c in selected if c.env == "gymnasium") == [
        "gymnasium/ppo/single/base/base",
        "gymnasium/ppo/single/dehb/dehb",
        "gymnasium/sac/single/base/base",
        "gymnasium/sac/single/dehb/dehb",
    ]
    assert {c.algo for c in selected if c.env == "wipe"} == {"sac"}
    assert all(expected_hours(c, preset) > 0 for c in selected)


def test_presets_load_and_the_paper_preset_is_exactly_the_papers_cells():
    paper = load_preset("paper")
    selected = cells(paper)
    # 3 envs x 2 algos + Wipe SAC, x 2 objectives x 5 experiments (Wipe has no PPO baseline),
    # less one baseline per pair (it spans both objectives) and the multi-objective dehb/rs
    # cells the paper has not (all but LunarLander's)
    assert len(selected) == (3 * 2 + 1) * 2 * 5 - 7 - 5
    assert not any(c.env == "wipe" and c.algo == "ppo" for c in selected)
    labels = {c.label for c in selected}
    assert "lunarlander/ppo/multi/dehb/rs" in labels and "ant/ppo/multi/dehb/rs" not in labels
    assert sum(c.experiment == "base/base" for c in selected) == 7
    assert "protocol=as_run" in paper.overrides
    # the cells beyond it have a preset of their own; the text's protocol another
    extra = cells(load_preset("paper_extra"))
    assert len(extra) == 5 and not {c.label for c in extra} & labels
    printed = load_preset("paper_printed")
    assert {
        c.label for c in cells(printed)
    } == labels and "protocol=as_printed" in printed.overrides
    assert paper.evaluation_seeds == tuple(range(11, 21)) and paper.optimisation_seeds == (
        1,
        2,
        3,
        4,
        5,
    )
    only = cells(paper, ["ant/sac/*/dehb/*"])
    assert {c.experiment for c in only} == {"dehb/base", "dehb/rs", "dehb/dehb"}
    assert {(c.env, c.algo) for c in only} == {("ant", "sac")}


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["experiments=[dehb/hpo]"], r"unknown experiment\(s\) \['dehb/hpo'\]"),
        (["cores=4"], r"unknown campaign key\(s\) \['cores'\]"),
        (["evaluation_seeds=[]"], r"`evaluation_seeds` is empty"),
        (["launcher=pbs"], r"unknown `launcher` 'pbs'; allowed: local, slurm, slurm_gpu, "),
    ],
)
def test_bad_presets_are_refused_with_the_key(overrides, message):
    with pytest.raises(CampaignError, match=message):
        load_preset("smoke", overrides)
    with pytest.raises(
        CampaignError,
        match="no campaign preset 'huge'; known: paper, paper_extra, paper_printed, smoke",
    ):
        load_preset("huge")
    with pytest.raises(CampaignError, match="no experiment cell selected"):
        cells(load_preset("smoke"), ["humanoid/*"])
    with pytest.raises(CampaignError, match="no experiment cell selected"):
        cells(load_preset("smoke"), [], ["*"])
    smoke = load_preset("smoke")
    kept = cells(smoke, [], ["*/base/base"])
    assert kept and not any(c.experiment == "base/base" for c in kept)


@pytest.mark.slow
def test_a_miniature_campaign_runs_resumes_and_feeds_the_tables(tmp_path):
    out = tmp_path / "campaign"
    command = [sys.executable, "-m", "launchers.campaign", "--preset", "smoke", "--out", str(out)]
    first = subprocess.run(
        [*command, *TINY], cwd=ROOT, capture_output=True, text=True, timeout=1200
    )
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    table = read_evaluations(out)  # from the manifest and the records; analysis validates
    assert len(table) == 6
    # every evaluation training's policy, kept beside its record and listed in the table
    assert all((out / policy).is_file() for policy in table["policy"]), table["policy"]
    written = read_evaluations(out / "evaluations.csv")  # what `analysis collect` wrote
    assert (
        written.sort_values(["hpo", "optimisation_seed", "evaluation_seed"])
        .reset_index(drop=True)
        .equals(
            read_campaign(out)
            .sort_values(["hpo", "optimisation_seed", "evaluation_seed"])
            .reset_index(drop=True)
        )
    )
    baseline = table[table["hpo"] == "base"]
    assert len(baseline) == 2 and baseline["optimisation_seed"].isna().all()
    optimised = table[table["hpo"] == "dehb"]
    assert set(optimised["optimisation_seed"]) == {1, 2}
    assert set(table["evaluation_seed"]) == {11, 12}
    # the two sweeps ran side by side: their trials' time windows overlap
    windows = []
    for run in ("run_1", "run_2"):
        lines = out / "sweeps" / "lunarlander_sac_single_dehb-base" / run / "trials.jsonl"
        trials_of_run = [json.loads(x) for x in lines.read_text().splitlines()]
        windows.append(
            (min(t["asked_at"] for t in trials_of_run), max(t["told_at"] for t in trials_of_run))
        )
    assert windows[0][0] < windows[1][1] and windows[1][0] < windows[0][1], windows
    # the incumbent was retrained: its searched values are in the trainings' configs
    sweep = out / "sweeps" / "lunarlander_sac_single_dehb-base" / "run_1"
    best = OmegaConf.to_container(OmegaConf.load(sweep / "optimization_results.yaml"))
    config = json.loads(optimised[optimised["optimisation_seed"] == 1]["config_json"].iloc[0])
    assert config["algo"]["tau"] == pytest.approx(best["best_params"]["algo.tau"])
    assert config["budget_steps"] is None  # the full budget
    # the sweep's incumbent curve: one value per trial from the first incumbent, never worse
    curves = read_incumbent_table(out / "incumbents.csv")
    trials = (sweep / "trials.jsonl").read_text().splitlines()
    assert set(curves["optimisation_seed"]) == {1, 2}
    curve = curves[curves["optimisation_seed"] == 1]
    assert len(curve) == len(trials)
    values = curve.sort_values("step")["incumbent_value"].to_numpy()
    assert (values[1:] <= values[:-1]).all()  # LunarLander: landing time, minimised
    assert values[-1] == pytest.approx(best["best_value"])

    # rerun: nothing is redone; lose one record: only that training reruns
    again = subprocess.run(
        [*command, *TINY], cwd=ROOT, capture_output=True, text=True, timeout=1200
    )
    assert again.returncode == 0 and "sweeps 0 run, 2 already done; trainings 0 run, 6" in (
        again.stdout
    )
    (
        out
        / "evaluations"
        / "lunarlander_sac_single_dehb-base"
        / "run_1"
        / "seed_12"
        / "run_record.json"
    ).unlink()
    third = subprocess.run(
        [*command, *TINY], cwd=ROOT, capture_output=True, text=True, timeout=1200
    )
    assert "trainings 1 run, 5 already done" in third.stdout, third.stdout[-2000:]
    assert len(read_evaluations(out)) == 6

    tables = subprocess.run(
        [
            sys.executable,
            "-m",
            "analysis",
            "tables",
            "--input",
            str(out),
            "--out",
            str(tmp_path / "t"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert tables.returncode == 0, tables.stderr[-3000:]
    # the table holds the campaign's cells with what the trainings measured
    perf = pd.read_csv(tmp_path / "t" / "task_performance.csv")
    assert sorted(zip(perf["hpo"], perf["rpo"], strict=True)) == [
        ("base", "base"),
        ("dehb", "base"),
    ]
    assert perf.set_index("hpo")["n_evaluations"].to_dict() == {"base": 2, "dehb": 4}
    final = read_evaluations(out)
    for hpo, rows in final.groupby("hpo"):
        runs = rows.groupby(rows["optimisation_seed"].fillna(-1))["o_goal_mean"].median()
        assert perf.set_index("hpo").loc[hpo, "median"] == pytest.approx(runs.median())


def test_tasks_run_side_by_side_within_their_pools():
    """The campaign's scheduler with sleeping tasks: pools never overfull, sweeps in parallel,
    a finished sweep's follow-up tasks run, the longest sweep starts first."""
    import threading
    import time

    from launchers.campaign_schedule import Task, run_side_by_side

    lock = threading.Lock()
    running = {"cpu": 0, "gpu": 0}
    peak = {"cpu": 0, "gpu": 0}
    started: list[str] = []

    def job(name, pool, slots, follow=()):
        def run():
            with lock:
                started.append(name)
                running[pool] += slots
                peak[pool] = max(peak[pool], running[pool])
            time.sleep(0.05)
            with lock:
                running[pool] -= slots
            return list(follow)

        return run

    trainings = [
        Task(f"t{i}", "training", "cpu", 1, float("inf"), job(f"t{i}", "cpu", 1)) for i in range(3)
    ]
    tasks = [
        Task("short", "sweep", "cpu", 2, 1.0, job("short", "cpu", 2)),
        Task("long", "sweep", "cpu", 2, 9.0, job("long", "cpu", 2, trainings)),
        Task("brax", "sweep", "gpu", 1, 5.0, job("brax", "gpu", 1)),
    ]
    run_side_by_side(tasks, {"cpu": 4.0, "gpu": 1.0}, max_sweeps=0)
    assert sorted(started) == sorted(["short", "long", "brax", "t0", "t1", "t2"])
    assert started[0] == "long" and peak["cpu"] == 4 and peak["gpu"] == 1
    started.clear()
    run_side_by_side(tasks[:2], {"cpu": 4.0, "gpu": 1.0}, max_sweeps=1)
    assert started.index("short") > started.index("long")  # one sweep at a time


def _campaign(out):
    """The campaign driver's command line for the smoke preset into `out`."""
    return [sys.executable, "-m", "launchers.campaign", "--preset", "smoke", "--out", str(out)]


@pytest.mark.slow
def test_a_failed_training_is_logged_and_the_campaign_exits_non_zero(tmp_path):
    out = tmp_path / "campaign"
    done = subprocess.run(
        [
            *_campaign(out),
            "experiments=[base/base]",
            "training_overrides=[algo.learning_rate=-1.0]",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 1
    failures = [json.loads(x) for x in (out / "failures.jsonl").read_text().splitlines()]
    assert len(failures) == 2 and {f["evaluation_seed"] for f in failures} == {11, 12}
    assert all(f["kind"] == "training" and "learning_rate" in f["log_tail"] for f in failures)
    assert "2 failed (failures.jsonl)" in done.stdout


@pytest.mark.slow
def test_a_stopped_campaign_resumes_its_interrupted_sweep(tmp_path):
    out = tmp_path / "campaign"
    command = [
        *_campaign(out),
        *TINY,
        "experiments=[dehb/base]",
        "optimisation_seeds=[1]",
        "sweep_overrides=[hydra/sweeper=random,hydra.sweeper.limits.n_trials=4]",
    ]
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    events = out / "sweeps" / "lunarlander_sac_single_dehb-base" / "run_1" / "sweeper_events.jsonl"
    deadline = time.time() + 600
    while time.time() < deadline and not (events.exists() and '"tell"' in events.read_text()):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 130 and "stopped by SIGTERM" in stdout
    journal = [json.loads(x) for x in events.read_text().splitlines()]
    assert journal[-1]["type"] == "stop" and journal[-1]["reason"] == "SIGTERM"
    told = sum(e["type"] == "tell" for e in journal)
    assert 1 <= told < 4  # interrupted mid-sweep
    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=1200)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert "resuming sweep" in again.stderr + again.stdout
    trials = (events.parent / "trials.jsonl").read_text().splitlines()
    assert len(trials) == 4 and len(read_evaluations(out)) == 2


@pytest.mark.slow
def test_two_drivers_on_one_out_share_the_work_and_one_table_has_it_all(tmp_path):
    """Driver A runs every cell, driver B (started at once) only the optimisation runs: they
    overlap, so each sweep and training is run by one of them and left alone by the other."""
    out = tmp_path / "campaign"
    a = subprocess.Popen([*_campaign(out), *TINY], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    b = subprocess.Popen(
        [*_campaign(out), "--only", "*/dehb/base", *TINY],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    out_a, _ = a.communicate(timeout=1500)
    out_b, _ = b.communicate(timeout=1500)
    assert a.returncode == 0 and b.returncode == 0, out_a[-2000:] + out_b[-2000:]
    left = [
        int(re.search(r"(\d+) folder\(s\) left to another driver", o)[1]) for o in (out_a, out_b)
    ]
    assert sum(left) >= 1  # they did meet
    table = read_evaluations(out / "evaluations.csv")  # the last collector saw every record
    assert len(table) == 6
    sweeps = list((out / "sweeps").glob("*/run_*/sweeper_events.jsonl"))
    assert len(sweeps) == 2
    for events in sweeps:  # one driver per sweep: one header, one stop
        kinds = [json.loads(x)["type"] for x in events.read_text().splitlines()]
        assert kinds.count("header") == 1 and kinds.count("stop") == 1
    logs = list((out / "evaluations").glob("*/*/seed_*/training.log"))
    assert len(logs) == 6
    assert all(p.read_text().count("=== ") == 1 for p in logs)  # no training ran twice


def test_the_simulation_runs_the_real_scheduler_between_its_bounds():
    """The smoke preset on simulated clusters: never below the lower bound, never above the
    sequential sum, one slot is sequential, more slots are faster."""
    from launchers.simulation import parse_pools, simulate

    preset = load_preset("smoke", ["optimisation_seeds=[1,2,3]"])
    selected = cells(preset)
    report, one = simulate(preset, selected, parse_pools("cpu=1"))
    _, many = simulate(preset, selected, parse_pools("cpu=16"))
    for figures in (one, many):
        assert figures["bound"] <= figures["makespan"] * (1 + 1e-9)
        assert figures["makespan"] <= figures["sequential"] * (1 + 1e-9)
    assert one["makespan"] == pytest.approx(one["sequential"])
    # one slot: the optimum is the sequential sum, so a sound lower bound is exactly it
    assert one["bound"] == pytest.approx(one["sequential"])
    assert many["makespan"] < one["makespan"] / 2  # three sweeps side by side
    assert re.search(
        r"^makespan \d+(\.\d+)? h \(lower bound \d+(\.\d+)? h\), sequential", report, re.M
    )
    assert "lunarlander/ppo/single/dehb/dehb" in report and "core-hours" in report
    with pytest.raises(CampaignError, match="cpu=<jobs>,gpu=<jobs>"):
        parse_pools("tpu=4")


def test_the_simulation_times_jobs_as_the_sweep_composes_them(tmp_path):
    """The protocol changes a cell's steps and job rate: both come from the sweep's dry run."""
    from launchers.simulation import cell_plan

    cell = Cell("ant", "ppo", "single", "dehb/dehb")
    printed = cell_plan(cell, load_preset("paper_printed"), tmp_path / "printed")
    run = cell_plan(cell, load_preset("paper"), tmp_path / "run")
    assert (printed.budgets[-1], printed.steps_per_s) == (5_242_880, 8000)
    assert (run.budgets[-1], run.steps_per_s) == (50_000_000, 77000)
    assert printed.cpus == run.cpus == 8


def test_a_campaign_killed_with_sigkill_takes_its_children_with_it(tmp_path):
    # kill -9 lets the campaign pass nothing on; its children (here a stand-in command, as
    # the campaign starts sweep drivers and trainings: from a worker thread) must still end
    code = (
        "import sys, threading; from pathlib import Path; "
        "from launchers.campaign_processes import Children; "
        "t = threading.Thread(target=Children().run, "
        "args=(['sleep', '300'], Path(sys.argv[1]))); t.start(); t.join()"
    )
    parent = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "log")], cwd=ROOT)

    def sleeper():
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(") ", 1)[1].split()
                cmdline = (stat.parent / "cmdline").read_bytes()
            except (FileNotFoundError, ProcessLookupError):
                continue
            if int(fields[1]) == parent.pid and cmdline.startswith(b"sleep\x00300"):
                return int(stat.parent.name)
        return None

    deadline = time.time() + 60
    while time.time() < deadline and sleeper() is None:
        time.sleep(0.05)
    child = sleeper()
    assert child is not None, "the child never started"
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 10
    while time.time() < deadline and Path(f"/proc/{child}").exists():
        time.sleep(0.05)
    assert not Path(f"/proc/{child}").exists() or _zombie(child), "an orphan ran on"


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(") ", 1)[1].startswith("Z")
    except FileNotFoundError:
        return True


def test_a_second_driver_is_kept_out_of_a_folder_another_holds(tmp_path):
    from hydra_plugins.hpo_rs_sweeper.files import sweep_lock

    from launchers.campaign import Campaign
    from launchers.campaign_driver import LOCK

    preset = load_preset("smoke")
    selected = cells(preset)
    campaign = Campaign(preset, tmp_path, selected)
    started: list[list[str]] = []  # what the campaign would have run (nothing, here)
    campaign.driver.children.run = lambda command, log_path: started.append(command) or 1
    cell = next(c for c in selected if c.experiment != "base/base")
    folder = campaign.sweep_dir(cell, 1)
    with sweep_lock(folder, LOCK, lock_folder=False):  # another driver works there
        assert campaign.sweep(cell, 1) is None
    assert started == [] and campaign.driver.tally.left_to_others == 1
    campaign.sweep(cell, 1)  # released: this driver takes it
    assert len(started) == 1 and f"hydra.sweep.dir={folder}" in started[0]
