"""The campaign driver: presets, cell selection, and a real miniature campaign, resumed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from analysis import io as analysis_io
from analysis import schema
from analysis.io import read_evaluations, read_incumbent_table
from launchers import campaign
from launchers.campaign import (
    CampaignError,
    cells,
    load_preset,
)

ROOT = Path(__file__).resolve().parents[2]


def test_the_campaigns_tables_have_the_columns_analysis_reads():
    # the driver imports nothing from analysis (layering), so the two copies are checked here
    assert set(campaign.COLUMNS) == set(schema.ALL_COLUMNS)
    assert campaign.INCUMBENT_COLUMNS == analysis_io.INCUMBENT_COLUMNS


def test_presets_load_and_the_paper_preset_is_the_whole_study():
    paper = load_preset("paper")
    selected = cells(paper)
    # 3 envs x 2 algos + Wipe SAC, x 2 objectives x 5 experiments (Wipe has no PPO baseline)
    assert len(selected) == (3 * 2 + 1) * 2 * 5
    assert not any(c.env == "wipe" and c.algo == "ppo" for c in selected)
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
    with pytest.raises(CampaignError, match="no campaign preset 'huge'; known: paper, smoke"):
        load_preset("huge")
    with pytest.raises(CampaignError, match="no experiment cell selected"):
        cells(load_preset("smoke"), ["humanoid/*"])


# A real campaign at a tiny scale: LunarLander SAC, the baseline and DEHB-free random search
# over hyperparameters (2 trials at the full, tiny budget), 1 optimisation run, 2 evaluation
# seeds. Every number is scaled down so the whole campaign takes a minute or two.
TINY = [
    "algorithms=[sac]",
    "experiments=[base/base,dehb/base]",
    "optimisation_seeds=[1]",
    "evaluation_seeds=[11,12]",
    "overrides=[budget.step_scale.sac=0.002,algo.eval_every_steps=250000,"
    "budget.eval_episodes=2,budget.final_eval_episodes=2]",
    "sweep_overrides=[hydra/sweeper=random,hydra.sweeper.limits.n_trials=2]",
    "workers=2",
]


@pytest.mark.slow
def test_a_miniature_campaign_runs_resumes_and_feeds_the_tables(tmp_path):
    out = tmp_path / "campaign"
    command = [sys.executable, "-m", "launchers.campaign", "--preset", "smoke", "--out", str(out)]
    first = subprocess.run(
        [*command, *TINY], cwd=ROOT, capture_output=True, text=True, timeout=1200
    )
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    table = read_evaluations(out)  # analysis validates the schema
    assert len(table) == 4
    baseline = table[table["hpo"] == "base"]
    assert len(baseline) == 2 and baseline["optimisation_seed"].isna().all()
    optimised = table[table["hpo"] == "dehb"]
    assert set(optimised["optimisation_seed"]) == {1} and set(table["evaluation_seed"]) == {11, 12}
    # the incumbent was retrained: its searched values are in the trainings' configs
    sweep = out / "sweeps" / "lunarlander_sac_single_dehb-base" / "run_1"
    best = OmegaConf.to_container(OmegaConf.load(sweep / "optimization_results.yaml"))
    config = json.loads(optimised["config_json"].iloc[0])
    assert config["algo"]["tau"] == pytest.approx(best["best_params"]["algo.tau"])
    assert config["budget_steps"] is None  # the full budget
    # the sweep's incumbent curve: one value per trial from the first incumbent, never worse
    curves = read_incumbent_table(out / "incumbents.csv")
    trials = (sweep / "trials.jsonl").read_text().splitlines()
    assert set(curves["optimisation_seed"]) == {1} and len(curves) == len(trials)
    values = curves.sort_values("step")["incumbent_value"].to_numpy()
    assert (values[1:] <= values[:-1]).all()  # LunarLander: landing time, minimised
    assert values[-1] == pytest.approx(best["best_value"])

    # rerun: nothing is redone; lose one record: only that training reruns
    again = subprocess.run(
        [*command, *TINY], cwd=ROOT, capture_output=True, text=True, timeout=1200
    )
    assert again.returncode == 0 and "sweeps 0 run, 1 already done; trainings 0 run, 4" in (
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
    assert "trainings 1 run, 3 already done" in third.stdout, third.stdout[-2000:]
    assert len(read_evaluations(out)) == 4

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
    )
    assert tables.returncode == 0, tables.stderr[-3000:]
    assert (tmp_path / "t" / "task_performance.csv").is_file()
