"""Real SBX trainings of a few thousand steps through `python -m hpo_rs`, as a user runs them."""

from __future__ import annotations

import base64
import json
import math
import os
import re
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from helpers_brax import BRAX_TINY

ROOT = Path(__file__).resolve().parents[2]

RECORD_FIELDS = {
    "config": dict,
    "seed": int,
    "budget_steps": int,
    "evaluations": list,
    "selected_checkpoint": dict,
    "objective_value": float,
    "direction": str,
    "o_goal_mean": float,
    "o_goal_std": float,
    "default_return_mean": float,
    "default_return_std": float,
    "n_episodes": int,
    "env_steps": int,
    "wall_s": float,
    "versions": dict,
    "evaluation_seeds": list,
    "final_evaluation_seeds": list,
}


def _run(tmp_path: Path, *overrides: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "HYDRA_FULL_ERROR": "1"}
    return subprocess.run(
        [sys.executable, "-m", "hpo_rs", *overrides, f"hydra.run.dir={tmp_path / 'run'}"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )


def _check_record(path: Path, *, algo: str, n_evals_min: int) -> dict:
    record = json.loads(path.read_text())
    for name, kind in RECORD_FIELDS.items():
        assert isinstance(record[name], kind), (name, record[name])
    assert record["algorithm"] == algo and record["environment"] == "lunarlander"
    assert record["direction"] == "minimize"
    assert len(record["evaluations"]) >= n_evals_min
    steps = [p["env_steps"] for p in record["evaluations"]]
    assert steps == sorted(steps) and steps[-1] == record["env_steps"]
    for point in record["evaluations"]:
        assert all(0 < g <= 1000 for g in point["o_goal"])
        assert (
            len(point["o_goal"])
            == point["n_episodes"]
            == record["spec"]["evaluation"]["n_episodes"]
            == 8  # the smoke budget's default
        )
    selected = record["selected_checkpoint"]
    best = min(p["objective_value"] for p in record["evaluations"])
    assert selected["objective_value"] == best  # paper protocol: best periodic evaluation
    assert record["n_episodes"] == record["spec"]["evaluation"]["final_n_episodes"] == 16
    assert math.isclose(record["objective_value"], record["o_goal_mean"])  # single objective
    assert record["versions"]["sbx-rl"] and record["versions"]["gymnasium"]
    assert record["config"]["algo"]["name"] == algo
    return record


@pytest.mark.slow
def test_ppo_training_writes_a_valid_run_record(tmp_path):
    out = _run(
        tmp_path,
        "env=lunarlander",
        "algo=ppo",
        "budget=smoke",
        "budget_steps=2100",
        "algo.n_steps=256",
        "algo.eval_every_steps=12000",
        "seed=3",
        "logger=tensorboard",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    record = _check_record(tmp_path / "run" / "run_record.json", algo="ppo", n_evals_min=2)
    # the whole rollouts of 256 steps that fit 2100 (SB3 alone would round up to 2304)
    assert record["env_steps"] == 2048
    # logger=tensorboard: the evaluations, SB3's losses and the training episodes' returns
    scalars = _assert_evaluations_tracked(record, tmp_path / "run" / "tensorboard")
    assert {"train/value_loss", "train/policy_gradient_loss"} <= set(scalars)
    # the training episodes' return is the shaped reward's, and says so
    assert "rollout/ep_rew_mean_shaped" in scalars and "rollout/ep_rew_mean" not in scalars
    assert max(step for step, _ in scalars["train/value_loss"]) == 2048
    # what a sweep reads: the told value as the last scalar, and the trial in HParams
    assert scalars["final/told_value"] == [(2048, pytest.approx(record["objective_value"]))]
    hparams, metrics = _hparams_session(tmp_path / "run" / "tensorboard" / "hparams")
    assert hparams["algo.learning_rate"] == pytest.approx(record["config"]["algo"]["learning_rate"])
    assert hparams["seed"] == 3 and {"reward.distance", "reward.scale"} <= set(hparams)
    assert "final/told_value" in metrics
    assert "o_goal" in out.stdout + out.stderr  # the human summary


def _tensorboard_scalars(folder):
    """Every scalar tag of the event files under `folder`: tag -> [(step, value)]."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(folder))
    events.Reload()
    return {
        tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]
    }


def _hparams_session(folder):
    """The HParams session tensorboardX wrote under `folder`: its values and metric tags."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import plugin_data_pb2

    events = EventAccumulator(str(folder))
    events.Reload()
    content = events.PluginTagToContent("hparams")
    start = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/session_start_info"])
    experiment = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/experiment"])
    values = {
        k: v.number_value if v.HasField("number_value") else v.string_value
        for k, v in start.session_start_info.hparams.items()
    }
    return values, {m.name.tag for m in experiment.experiment.metric_infos}


def _wandb_run(folder):
    """The history rows and the config of the one offline W&B run under `folder`.

    W&B 0.31 has no Python reader for its `.wandb` files (its core is in Go): the file is a
    7-byte header and LevelDB-log blocks (32 KiB; records of a 7-byte header: CRC, length,
    type 1 full / 2 first / 3 middle / 4 last) of W&B's own protobuf `Record`s.
    """
    from wandb.proto import wandb_internal_pb2

    (path,) = folder.glob("offline-run-*/run-*.wandb")
    data, pos, chunk, records = path.read_bytes(), 7, b"", []
    while pos + 7 <= len(data):
        left = 32768 - pos % 32768
        length, kind = int.from_bytes(data[pos + 4 : pos + 6], "little"), data[pos + 6]
        if left < 7 or kind == 0:
            pos += left  # block trailer or padding
            continue
        chunk += data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):
            record = wandb_internal_pb2.Record()
            record.ParseFromString(chunk)
            records.append(record)
            chunk = b""
    history = [
        {i.key or "/".join(i.nested_key): json.loads(i.value_json) for i in r.history.item}
        for r in records
        if r.WhichOneof("record_type") == "history"
    ]
    (run,) = [r.run for r in records if r.WhichOneof("record_type") == "run"]
    config = {i.key: json.loads(i.value_json) for i in run.config.update}
    return history, config


def _assert_evaluations_tracked(record, folder):
    scalars = _tensorboard_scalars(folder)
    expected = [(p["env_steps"], p["o_goal_mean"]) for p in record["evaluations"]]
    assert [s for s, _ in scalars["eval/o_goal_mean"]] == [s for s, _ in expected]
    assert [v for _, v in scalars["eval/o_goal_mean"]] == pytest.approx([v for _, v in expected])
    assert len(scalars["eval/default_return_mean"]) == len(expected)
    return scalars


@pytest.mark.slow
def test_sac_training_writes_a_valid_run_record(tmp_path):
    out = _run(
        tmp_path,
        "env=lunarlander",
        "algo=sac",
        "budget=smoke",
        "budget_steps=400",
        "algo.eval_every_steps=10000",
        "objective=multi",
        "budget.eval_episodes=3",
        "evaluation.fitness=best_periodic",
        "logger=wandb",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    record = json.loads((tmp_path / "run" / "run_record.json").read_text())
    assert record["objective"] == "multi"
    # logger=wandb (offline): one run in the job dir, its config the resolved config, the
    # evaluations against env steps and SB3's SAC losses
    history, config = _wandb_run(tmp_path / "run" / "wandb")
    evaluations = [
        (h["env_steps"], h["eval/o_goal_mean"]) for h in history if "eval/o_goal_mean" in h
    ]
    assert evaluations == [
        (p["env_steps"], pytest.approx(p["o_goal_mean"])) for p in record["evaluations"]
    ]
    assert any("train/critic_loss" in h for h in history)
    told = [h["final/told_value"] for h in history if "final/told_value" in h]
    assert told == [pytest.approx(record["objective_value"])]  # what the sweeper was told
    assert config["objective"]["name"] == "multi" and config["budget_steps"] == 400
    # multi objective for a minimised o_goal: E + sigma over the fresh evaluation episodes
    final = record["final_evaluation"]
    assert math.isclose(final["objective_value"], record["o_goal_mean"] + record["o_goal_std"])
    # best_periodic: the sweeper is told the selected checkpoint's periodic value (3 episodes)
    selected = record["selected_checkpoint"]
    assert selected["fitness"] == "best_periodic" and selected["n_episodes"] == 3
    assert math.isclose(
        selected["objective_value"], selected["o_goal_mean"] + selected["o_goal_std"]
    )
    assert record["objective_value"] == selected["objective_value"]
    assert final["n_episodes"] == record["n_episodes"] == 16  # o_goal: the fresh episodes
    assert len(record["evaluations"]) == 4  # every 120 steps and the end at 400
    assert [p["env_steps"] for p in record["evaluations"]] == [120, 240, 360, 400]


@pytest.mark.slow
def test_one_job_trains_a_list_of_seeds(tmp_path):
    out = _run(
        tmp_path,
        "algo=ppo",
        "budget=smoke",
        "budget_steps=1024",
        "algo.n_steps=256",
        "algo.eval_every_steps=10000",
        "budget.eval_episodes=2",
        "budget.final_eval_episodes=2",
        "seed=[3,4]",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    records = [
        json.loads((tmp_path / "run" / f"seed_{s}" / "run_record.json").read_text()) for s in (3, 4)
    ]
    assert [r["seed"] for r in records] == [3, 4]
    assert records[0]["evaluation_seeds"] != records[1]["evaluation_seeds"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("algo.learning_rate=-1", "`algo.learning_rate` (-1.0) must be > 0"),
        ("env=moon", "Could not find 'env/moon'"),
    ],
)
def test_bad_input_fails_before_training_and_writes_no_record(tmp_path, override, message):
    out = _run(tmp_path, "algo=sac", "budget=smoke", override)
    assert out.returncode != 0
    assert message in out.stderr
    assert not (tmp_path / "run" / "run_record.json").exists()


@pytest.mark.slow
def test_wipe_sac_training_writes_a_valid_run_record(tmp_path):
    # 5 training envs in subprocesses (the Wipe baseline), 200 steps, evaluations at 100, 200.
    out = _run(
        tmp_path,
        "env=wipe",
        "algo=sac",
        "budget=smoke",
        "budget_steps=200",
        "budget.final_eval_episodes=2",
        "env.reward.weights.unit_wiped_reward=80.0",
        "seed=2",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    record = json.loads((tmp_path / "run" / "run_record.json").read_text())
    for name, kind in RECORD_FIELDS.items():
        assert isinstance(record[name], kind), (name, record[name])
    assert record["environment"] == "wipe" and record["direction"] == "maximize"
    assert record["env_steps"] == 200 and record["config"]["algo"]["n_envs"] == 5
    assert [p["env_steps"] for p in record["evaluations"]] == [100, 200]
    final = record["final_evaluation"]
    assert final["n_episodes"] == 2 and len(final["wiped_pegs"]) == 2
    # o_goal is the amount wiped: 1.408 per peg (+0.718 for all 100), whatever the weights
    assert all(0.0 <= g <= 141.6 for g in final["o_goal"])
    assert all(
        math.isclose(g, 1.40805 * n, rel_tol=1e-4)
        for g, n in zip(final["o_goal"], final["wiped_pegs"], strict=True)
    )
    reward = record["reward"]
    assert reward["weights"]["unit_wiped_reward"] == 80.0 and reward["normalization"] == "robosuite"
    assert reward["applied_normalization_factor"] == pytest.approx(500 / (8000 + 500 * 40.81))
    assert record["versions"]["robosuite"] and record["versions"]["mujoco"]


@pytest.mark.slow
def test_an_infeasible_wipe_configuration_is_a_recorded_failure(tmp_path):
    out = _run(
        tmp_path,
        "env=wipe",
        "algo=sac",
        "budget=smoke",
        "env.reward.weights.unit_wiped_reward=5.0",
    )
    assert out.returncode != 0
    assert "InfeasibleConfig" in out.stderr and "distance_multiplier = 5" in out.stderr
    record = json.loads((tmp_path / "run" / "run_record.json").read_text())
    assert record["status"] == "infeasible" and "task_complete_reward" in record["reason"]
    assert "evaluations" not in record  # nothing was trained


@pytest.mark.slow
# Each Brax environment and each Brax trainer once (most of a case's minutes are XLA
# compilation); every env x algo pair's composed config is checked by tests/config.
@pytest.mark.parametrize(("env", "algo"), [("ant", "ppo"), ("humanoid", "sac")])
def test_brax_training_writes_a_valid_run_record(tmp_path, env, algo):
    out = _run(
        tmp_path,
        f"env={env}",
        f"algo={algo}",
        "budget=smoke",
        "env.max_episode_steps=100",
        "budget.eval_episodes=4",
        "budget.final_eval_episodes=6",
        *BRAX_TINY[algo],
        "budget_steps=1280" if algo == "ppo" else "budget_steps=1024",
        # SAC: weights off their defaults, so the explicit scaling's normalisation shows
        *(["env.reward.weights.forward=3.0"] if algo == "sac" else []),
        "logger=tensorboard",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    record = json.loads((tmp_path / "run" / "run_record.json").read_text())
    # logger=tensorboard: our evaluations and Brax's training metrics, never its own eval/*
    scalars = _assert_evaluations_tracked(record, tmp_path / "run" / "tensorboard")
    loss = "training/v_loss" if algo == "ppo" else "training/critic_loss"
    assert loss in scalars and not any(t.startswith("eval/episode") for t in scalars)
    for name, kind in RECORD_FIELDS.items():
        assert isinstance(record[name], kind), (name, record[name])
    assert record["environment"] == env and record["direction"] == "maximize"
    evaluations = record["evaluations"]
    steps = [p["env_steps"] for p in evaluations]
    # Brax trains exactly the budget here (whole units fit it: brax_schedule; every rung and
    # batch choice of the paper's schedule is checked by tests/unit/test_brax_env.py)
    assert steps == sorted(steps) and steps[-1] == record["env_steps"] == record["budget_steps"]
    assert len(evaluations) == 2
    assert all(len(p["o_goal"]) == 4 for p in evaluations)
    final = record["final_evaluation"]
    assert final["n_episodes"] == 6 and all(1 <= n <= 100 for n in final["length"])
    best = max(p["objective_value"] for p in evaluations)
    assert record["selected_checkpoint"]["objective_value"] == best
    reward = record["reward"]
    if algo == "sac":  # explicit scaling: weights rescaled to the defaults' L1 norm, alpha 5
        assert reward["normalization"] == "l1" and reward["scale"] == 5.0
        defaults_l1 = {"ant": 1.0 + 1.0 + 0.5, "humanoid": 1.25 + 5.0 + 0.1}[env]
        assert reward["weights"]["forward"] == 3.0
        assert sum(reward["effective_weights"].values()) == pytest.approx(defaults_l1)
        ratios = {k: reward["effective_weights"][k] / v for k, v in reward["weights"].items()}
        assert len({round(r, 12) for r in ratios.values()}) == 1  # one common factor
    assert record["versions"]["brax"] and record["versions"]["jax"]
    # the re-evaluation and the replay once (PPO on Ant): the same programs for every Brax
    # agent (`hpo_rs.algos.brax_rollout`); a Humanoid evaluator compiles for minutes here
    _assert_brax_policy_kept(tmp_path / "run", record, reevaluated=algo == "ppo")


def _assert_brax_policy_kept(job: Path, record: dict, reevaluated: bool) -> None:
    """The selected parameters are upstream's checkpoint beside the record, and they act.

    `reevaluated`: they also come back as the policy that scored what the record says (to
    float tolerance: the evaluation sums on the device in float32), and play.
    """
    from hpo_rs import load_policy
    from hpo_rs.policies import play, reevaluate

    entry = record["policy"]
    assert entry["format"] == "brax-checkpoint-zip"
    assert (job / entry["file"]).stat().st_size == entry["bytes"] > 0
    assert entry["env_steps"] == record["selected_checkpoint"]["env_steps"]
    final = record["final_evaluation"]
    if reevaluated:  # every final episode again in the training's own jitted evaluation
        episodes = reevaluate(job)
        assert episodes.o_goal == pytest.approx(final["o_goal"], rel=1e-5, abs=1e-5)
        assert episodes.length.tolist() == final["length"]
        # two episodes into Brax's viewer, each state of each step
        out, lines = play(job, job / "x.html", episodes=2)
        shown = [int(re.search(r"after (\d+) steps", line)[1]) for line in lines]  # type: ignore[index]
        assert len(lines) == 2 and all(1 <= n <= 100 for n in shown)
        assert f"recorded: {final['o_goal'][0]:.4g}" in lines[0], lines
        page = out.read_text()
        encoded = re.search(r'var system = "([^"]+)"', page)
        assert encoded, page[:500]
        system = json.loads(zlib.decompress(base64.b64decode(encoded[1])))
        assert len(system["states"]["x"]) == sum(shown) + 2  # each reset and every step
        with pytest.raises(ValueError, match=r"render to a \.html file"):
            play(job, job / "x.gif")
    actions = load_policy(job)(np.zeros((2, _observation_size(record)), dtype=np.float32))
    assert actions.shape[0] == 2 and np.all(np.abs(actions) <= 1.0)


def _observation_size(record: dict) -> int:
    from hpo_rs.envs import make_env
    from hpo_rs.policies import run_spec

    return int(make_env(run_spec(record).env, reward="canonical").observation_size)
