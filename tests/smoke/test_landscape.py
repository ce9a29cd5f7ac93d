"""A real landscape grid in miniature: LunarLander PPO, 2 x 2 points x 2 seeds, tiny budget.

The basic sweeper trains every point, the callback writes the published layout that
`analysis` reads and draws, and a training without a record is listed, not dropped.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from analysis.figures import landscape_figures
from analysis.io import read_landscape
from launchers.landscape import LandscapeTable

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_a_miniature_landscape_writes_the_table_analysis_plots(tmp_path):
    sweep, table = tmp_path / "grid", tmp_path / "landscapes" / "gae_lambda_velocity.csv"
    command = [
        sys.executable,
        "-m",
        "hpo_rs",
        "experiment=landscape/gae_lambda_velocity",
        "protocol=as_printed",  # 1 env: a tiny budget is whole rollouts of 1,024 steps
        "landscape.points=2",
        "landscape.seeds=[0,1]",
        "budget=smoke",
        "budget.step_scale.ppo=0.002",
        "hydra/launcher=basic",  # in-process: the 8 trainings share compiled programs
        f"hydra.sweep.dir={sweep}",
        f"landscape.table={table}",
        "-m",
    ]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    rows = list(csv.reader(table.read_text().splitlines()))
    assert rows[0] == ["hyperparameter", "weight", "hp_value", "weight_value", "seed", "o_goal"]
    records = [json.loads(p.read_text()) for p in sorted(sweep.glob("*/run_record.json"))]
    assert len(records) == 8
    expected = {}
    for r in records:
        key = (
            r["config"]["algo"]["gae_lambda"],
            r["config"]["env"]["reward"]["weights"]["velocity"],
        )
        expected.setdefault(key, {})[r["config"]["seed"]] = r["o_goal_mean"]
    assert {(0.8, 0.0), (0.8, 10.0), (1.0, 0.0), (1.0, 10.0)} == set(expected)
    assert len(rows) == 1 + 8  # long rows: one per training
    for name, weight_name, hp, weight, seed, value in rows[1:]:
        assert (name, weight_name) == ("gae_lambda", "velocity")
        assert float(value) == expected[(float(hp), float(weight))][int(seed)]
    grid = read_landscape(table)  # analysis reads it as it reads the published grids
    assert len(grid) == 8 and set(grid["weight"]) == {"velocity"}
    (tmp_path / "figures").mkdir()
    assert landscape_figures({"gae_lambda_velocity": grid}, tmp_path / "figures")

    # one training lost: its point keeps the other seed and the loss is listed
    (sweep / "3" / "run_record.json").unlink()
    lost = records[3]["config"]
    LandscapeTable(str(table), "gae_lambda", "velocity").on_multirun_end(
        OmegaConf.load(sweep / "multirun.yaml")
    )
    missing = list(csv.reader(table.with_suffix(".missing.csv").read_text().splitlines()))
    assert missing[1:] == [
        [
            str(lost["algo"]["gae_lambda"]),
            str(lost["env"]["reward"]["weights"]["velocity"]),
            str(lost["seed"]),
        ]
    ]
    assert len(read_landscape(table)) == 7

    # the same command again resumes: 7 records reused as they are, the lost one retrained
    before = {p: p.stat().st_mtime_ns for p in sweep.glob("*/run_record.json")}
    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    assert (again.stdout + again.stderr).count("reusing the finished record") == 7
    assert all(p.stat().st_mtime_ns == t for p, t in before.items())
    assert (sweep / "3" / "run_record.json").is_file()
    assert len(read_landscape(table)) == 8 and not table.with_suffix(".missing.csv").exists()
