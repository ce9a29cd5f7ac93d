"""Your own environment through the command line: real trainings and sweeps of generic envs."""

from __future__ import annotations

import json

import pytest
from helpers_brax import BRAX_TINY
from helpers_cli import hpo_rs as _hpo_rs

TINY_PPO_SWEEP = (
    "algo=ppo",
    "budget=smoke",
    "env.max_episode_steps=100",
    "budget.eval_episodes=2",
    "budget.final_eval_episodes=2",
    "algo.n_steps=128",  # rollouts of 128; the searched batch sizes {32, 64, 128} divide it
    "algo.eval_every_steps=1423",  # x0.09: every 128 steps, the smallest rung
    "hydra.sweeper.fidelity.max=1152",  # rungs 128, 384, 1152
)


@pytest.mark.slow
def test_a_mujoco_env_trains_with_zero_code(tmp_path):
    out = _hpo_rs(
        tmp_path,
        "env=gymnasium",
        "env.id=Hopper-v5",
        "algo=sac",
        "budget=smoke",
        "algo.training_steps=50000",  # x0.012: 600 steps, one evaluation
        "algo.eval_every_steps=50000",
        f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    record = json.loads((tmp_path / "run" / "run_record.json").read_text())
    assert (record["environment"], record["env_steps"]) == ("hopper_v5", 600)
    assert record["reward"]["terms"] == ["reward_forward", "reward_ctrl", "reward_survive"]
    # at the default weights the shaped reward is the env's own: o_goal (the own return) is
    # the default-shaped return, episode by episode
    final = record["final_evaluation"]
    assert final["o_goal"] == pytest.approx(final["default_return"], rel=1e-12)
    assert len(final["o_goal"]) == 16


@pytest.mark.slow
def test_a_sweep_searches_hyperparameters_and_discovered_weights(tmp_path):
    sweep_dir = tmp_path / "sweep"
    out = _hpo_rs(
        tmp_path,
        "env=gymnasium",
        "env.id=HalfCheetah-v5",
        *TINY_PPO_SWEEP,
        "hydra.sweeper.limits.n_trials=3",
        f"hydra.sweep.dir={sweep_dir}",
        "-m",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    trials = [json.loads(line) for line in (sweep_dir / "trials.jsonl").read_text().splitlines()]
    assert len(trials) == 3 and all(t["status"] == "ok" for t in trials)
    searched = set().union(*(t["config"] for t in trials))
    assert {"algo.learning_rate", "++env.reward.weights.reward_forward"} <= searched
    assert "++env.reward.weights.reward_ctrl" in searched
    for path in sweep_dir.rglob("run_record.json"):
        record = json.loads(path.read_text())
        trial = next(
            t
            for t in trials
            if t["config"]["algo.learning_rate"] == record["config"]["algo"]["learning_rate"]
        )
        assert record["reward"]["effective_weights"]["reward_forward"] == pytest.approx(
            trial["config"]["++env.reward.weights.reward_forward"]
        )


@pytest.mark.slow
def test_a_terms_function_from_a_users_module_drives_a_sweep(tmp_path):
    sweep_dir = tmp_path / "sweep"
    out = _hpo_rs(
        tmp_path,
        "env=gymnasium",
        "env.id=MountainCar-v0",
        "env.reward.terms_fn=user_terms:speed",
        *TINY_PPO_SWEEP,
        "hydra.sweeper.limits.n_trials=2",
        f"hydra.sweep.dir={sweep_dir}",
        "-m",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    trials = [json.loads(line) for line in (sweep_dir / "trials.jsonl").read_text().splitlines()]
    assert len(trials) == 2 and all(t["status"] == "ok" for t in trials)
    assert all("++env.reward.weights.speed" in t["config"] for t in trials)
    records = [json.loads(p.read_text()) for p in sweep_dir.rglob("run_record.json")]
    assert len(records) == 2 and all(r["reward"]["terms"] == ["reward", "speed"] for r in records)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("function", "message"),
    [
        ("user_terms:raises", "ZeroDivisionError"),
        ("user_terms:not_a_number", "not a number"),
        ("user_terms:omits_a_term", "missing ['height']"),
    ],
)
def test_a_broken_terms_function_is_one_error_before_any_training(tmp_path, function, message):
    sweep_dir = tmp_path / "sweep"
    out = _hpo_rs(
        tmp_path,
        "env=gymnasium",
        "env.id=MountainCar-v0",
        f"env.reward.terms_fn={function}",
        "algo=ppo",
        "budget=smoke",
        f"hydra.sweep.dir={sweep_dir}",
        "-m",
        timeout=300,
    )
    assert out.returncode != 0
    assert message in out.stderr
    assert not sweep_dir.exists() or not list(sweep_dir.rglob("run_record.json"))
    assert not (sweep_dir / "trials.jsonl").exists()


@pytest.mark.slow
def test_a_brax_env_trains_through_the_generic_adapter(tmp_path):
    out = _hpo_rs(
        tmp_path,
        "env=brax",
        "env.name=hopper",
        "algo=ppo",
        "budget=smoke",
        "env.max_episode_steps=100",
        "budget.eval_episodes=4",
        "budget.final_eval_episodes=4",
        *BRAX_TINY["ppo"],
        "budget_steps=1280",
        "+env.reward.weights.reward_healthy=2.0",
        f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    record = json.loads((tmp_path / "run" / "run_record.json").read_text())
    assert record["environment"] == "hopper" and record["env_steps"] == 1280
    assert record["reward"]["terms"] == ["reward_ctrl", "reward_forward", "reward_healthy"] or set(
        record["reward"]["terms"]
    ) == {"reward_ctrl", "reward_forward", "reward_healthy"}
    assert record["reward"]["effective_weights"]["reward_healthy"] == 2.0
    assert "cpu_aot_loader" not in out.stderr  # the probe compiles under the ISA cap too
