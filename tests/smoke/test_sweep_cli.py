"""A real DEHB sweep of real trainings through `python -m hpo_rs ... -m` (local launcher)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from helpers_brax import BRAX_TINY


@pytest.mark.slow
def test_a_tiny_dehb_sweep_on_ant(tmp_path):
    # 4 trials of the combined search (hyperparameters and reward weights), 2 jobs at a time,
    # all jobs sharing one JAX compilation cache.
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "HYDRA_FULL_ERROR": "1"}
    sweep_dir = tmp_path / "sweep"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "hpo_rs",
            "env=ant",
            "algo=ppo",
            "search=combined",
            "budget=smoke",
            "env.max_episode_steps=100",
            "budget.eval_episodes=4",
            "budget.final_eval_episodes=4",
            *BRAX_TINY["ppo"],  # the searched batch sizes {4, 8, 16} all suit 8 envs
            "algo.eval_every_steps=2560",  # x0.0625: every 160 steps, the smallest rung
            "hydra.sweeper.limits.n_trials=4",
            "hydra.sweeper.fidelity.max=1280",
            f"compilation_cache_dir={tmp_path / 'jax_cache'}",
            f"hydra.sweep.dir={sweep_dir}",
            "-m",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
        timeout=1500,
    )
    assert out.returncode == 0, out.stderr[-4000:]
    trials = [json.loads(line) for line in (sweep_dir / "trials.jsonl").read_text().splitlines()]
    assert len(trials) == 4 and all(t["status"] == "ok" for t in trials)
    searched = {k for t in trials for k in t["config"]}
    assert {"algo.learning_rate", "env.reward.weights.forward"} <= searched
    records = list(sweep_dir.rglob("run_record.json"))
    assert len(records) == 4
    trained = [json.loads(path.read_text())["env_steps"] for path in records]
    assert sum(t["cost"] for t in trials) == sum(trained)  # the sweeper counts what trained
    for path in records:
        record = json.loads(path.read_text())
        assert record["environment"] == "ant"
        # within one update of the trial's budget (batch 16: 320 steps), never past it unless
        # the budget is below one update, which is the least Brax can train
        steps, budget = record["env_steps"], record["budget_steps"]
        assert budget - 320 < steps <= max(budget, 320)
    assert (sweep_dir / "incumbent.jsonl").is_file()
    assert any((tmp_path / "jax_cache").iterdir())  # the jobs shared the compilation cache


@pytest.mark.slow
def test_an_invalid_fixed_setting_is_one_error_before_any_training(tmp_path):
    """hpo_rs declares its check (`validate_task: hpo_rs.run:check_config`): the driver builds
    the first trial's run spec before any job, so a bad value is one error naming the key."""
    sweep_dir = tmp_path / "sweep"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "hpo_rs",
            "-m",
            "env=lunarlander",
            "algo=ppo",
            "algo.n_epochs=0",
            f"hydra.sweep.dir={sweep_dir}",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={**os.environ, "JAX_PLATFORMS": "cpu"},
        timeout=300,
    )
    assert out.returncode != 0
    assert "`algo.n_epochs` (0) must be >= 1" in out.stderr
    assert "validate_task=hpo_rs.run:check_config" in out.stderr
    assert not sweep_dir.exists() or not any(p.is_dir() for p in sweep_dir.iterdir())  # no job
