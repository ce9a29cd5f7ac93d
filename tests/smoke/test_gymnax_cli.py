"""JAX-native trainings through the command line: `env=gymnax`, rejax's PPO and SAC, for real.

Tiny budgets: a CartPole PPO training is two rollouts of 2,048 steps (SB3's defaults), a
Pendulum SAC one 600 steps; a sweep's jobs each train two seeds in one vmapped program.
"""

from __future__ import annotations

import json
import re

import pytest
from helpers_cli import hpo_rs

from hpo_rs.policies import reevaluate

CARTPOLE = (
    "env=gymnax",
    "env.id=CartPole-v1",
    "algo=ppo",
    "budget=smoke",
    "algo.training_steps=50000",  # x0.09: 4,500 steps, 2 rollouts of 2,048
    "algo.eval_every_steps=25000",  # every 2,250: an evaluation after each rollout
    "budget.eval_episodes=4",
    "budget.final_eval_episodes=4",
)


def _record(folder):
    return json.loads((folder / "run_record.json").read_text())


@pytest.mark.slow
def test_a_cartpole_training_records_keeps_and_replays_its_policy_like_any(tmp_path):
    out = hpo_rs(tmp_path, *CARTPOLE, "seed=3", f"hydra.run.dir={tmp_path / 'run'}")
    assert out.returncode == 0, out.stderr[-3000:]
    record = _record(tmp_path / "run")
    assert record["status"] == "ok" and record["environment"] == "cartpole_v1"
    assert record["env_steps"] == 4096 and record["budget_steps"] == 4500
    assert [e["env_steps"] for e in record["evaluations"]] == [2048, 4096]
    assert record["versions"]["rejax"] == "0.1.3" and record["versions"]["gymnax"] == "0.0.9"
    assert record["reward"]["effective_weights"] == {"reward": 1.0}
    assert record["policy"]["format"] == "rejax-actor"
    # the saved policy, read back, gives the record's final evaluation episode for episode
    again = reevaluate(tmp_path / "run")
    assert list(again.o_goal) == record["final_evaluation"]["o_goal"]
    assert list(again.length) == record["final_evaluation"]["length"]
    gif = tmp_path / "e.gif"
    play = hpo_rs(tmp_path, "play", str(tmp_path / "run"), "--out", str(gif), cache=False)
    assert play.returncode == 0, play.stderr[-3000:]
    assert gif.stat().st_size > 0
    first = record["final_evaluation"]["o_goal"][0]
    assert re.search(rf"o_goal {first:.4g}, .*\(recorded: {first:.4g}, ", play.stdout)


@pytest.mark.slow
def test_a_jobs_seeds_train_in_one_program_each_its_own_run_the_same_twice(tmp_path):
    """Each seed of `seed=[3,4]` is its own training with its own record and policy, and the
    job is reproducible. (Beside another seed, XLA compiles the vmapped program for a batch
    of two, which may round floats otherwise than a training alone: like another CPU.)"""
    runs = []
    for name in ("first", "again"):  # again: its programs from the persistent cache
        run_dir = f"hydra.run.dir={tmp_path / name}"
        out = hpo_rs(tmp_path, *CARTPOLE, "seed=[3,4]", run_dir, probe=True)
        assert out.returncode == 0, out.stderr[-3000:]
        # no library noise: JAX's backend probe, XLA's C++ warnings (glog's `W1225 ...`)
        said = out.stdout + out.stderr
        assert "Unable to initialize backend" not in said
        noise = re.findall(r"^[WI]\d{4} \d.*$", said, re.MULTILINE)
        assert not noise, noise
        assert "XLA's C++ warnings are off here (TF_CPP_MIN_LOG_LEVEL=2" in said
        assert "without xla_cpu_max_isa" not in said  # capped (the default): no hint due
        runs.append([_record(tmp_path / name / f"seed_{seed}") for seed in (3, 4)])
        for seed in (3, 4):
            assert (tmp_path / name / f"seed_{seed}" / "policy.zip").is_file()
    (three, four), again = runs
    assert (three["seed"], four["seed"]) == (3, 4)
    assert three["evaluations"] != four["evaluations"]  # two trainings, not one twice
    for first, second in zip(runs[0], again, strict=True):
        for key in ("evaluations", "final_evaluation", "objective_value", "env_steps"):
            assert first[key] == second[key], key


@pytest.mark.slow
def test_pendulum_trains_with_sac_and_its_terms_come_from_a_test_module(tmp_path):
    out = hpo_rs(
        tmp_path,
        "env=gymnax",
        "env.id=Pendulum-v1",
        "algo=sac",
        "budget=smoke",
        "algo.training_steps=50000",  # x0.012: 600 steps
        "algo.eval_every_steps=25000",
        "budget.eval_episodes=2",
        "budget.final_eval_episodes=2",
        "env.reward.terms_fn=jax_terms:cart_terms",  # any (obs, ...) -> scalars: obs[0], obs[2]
        "+env.reward.weights.centre=2.0",
        f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert out.returncode == 0, out.stderr[-3000:]
    record = _record(tmp_path / "run")
    assert record["env_steps"] == 600 and record["algorithm"] == "sac"
    assert record["reward"]["effective_weights"] == {"reward": 1.0, "centre": 2.0, "upright": 0.0}
    # o_goal is the own return: Pendulum's reward is a cost, never above 0
    assert all(v <= 0 for v in record["final_evaluation"]["o_goal"])


@pytest.mark.slow
def test_a_broken_terms_function_stops_a_sweep_before_any_job(tmp_path):
    out = hpo_rs(
        tmp_path,
        *CARTPOLE,
        "env.reward.terms_fn=jax_terms:a_vector",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
        "-m",
    )
    assert out.returncode != 0
    assert "term 'position' has shape (4,); a term must be a scalar" in out.stderr
    assert not list((tmp_path / "sweep").rglob("run_record.json"))


@pytest.mark.slow
def test_a_packed_sweep_of_cartpole_shapes_trains_each_program_in_one_job(tmp_path):
    """A test module's terms drive a packed sweep: its 4 trials go out in one job per batch
    size (a shape: its own program), each trial's two seeds beside the others'."""
    sweep = tmp_path / "sweep"
    out = hpo_rs(
        tmp_path,
        *CARTPOLE,
        "env.reward.terms_fn=jax_terms:cart_terms",
        "algo.n_steps=512",  # rungs of whole rollouts; the searched batch sizes divide it
        "algo.eval_every_steps=5600",  # x0.09: every 504 steps, below the smallest rung
        "hydra.sweeper.fidelity.max=4608",  # rungs 512, 1536, 4608
        "hydra.sweeper.limits.n_trials=4",
        "sweep_budget.seeds=[1,2]",
        "hydra.sweeper.seeds.mode=all",
        "hydra.sweeper.pack.size=4",
        "hydra.sweeper.n_workers=1",  # every trial asked before the first job goes out
        f"hydra.sweep.dir={sweep}",
        "-m",
        probe=True,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    # the driver's resolvers and checks start JAX too: no probe line there either
    assert "Unable to initialize backend" not in out.stdout + out.stderr
    trials = [json.loads(line) for line in (sweep / "trials.jsonl").read_text().splitlines()]
    assert len(trials) == 4 and all(t["status"] == "ok" for t in trials)
    assert {"++env.reward.weights.centre", "algo.learning_rate"} <= {
        k for t in trials for k in t["config"]
    }
    packs: dict[str, set[int]] = {}
    for t in trials:
        (job,) = t["job_ids"]
        packs.setdefault(job.rpartition("+")[0], set()).add(t["config"]["algo.batch_size"])
    sizes = {t["config"]["algo.batch_size"] for t in trials}
    assert len(packs) == len(sizes) and all(len(s) == 1 for s in packs.values())
    records = sorted(sweep.rglob("run_record.json"))
    assert len(records) == 8  # every trial's two seeds, each its own record
    assert sum(t["cost"] for t in trials) == sum(_record(r.parent)["env_steps"] for r in records)
    assert all(_record(r.parent)["compile_wall_s"] > 0 for r in records)
