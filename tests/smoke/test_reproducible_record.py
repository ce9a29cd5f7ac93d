"""The same training twice on one machine: the identical record, apart from its times.

The policy file's checksum and size are times too: SB3's model zip stamps its entries and
stores the training's start time, so the two files differ there; the policies are compared.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hpo_rs import load_policy
from hpo_rs.run import run

TIMES = ("wall_s", "train_wall_s", "eval_wall_s")


@pytest.mark.slow
def test_the_same_training_twice_gives_the_identical_record_apart_from_times(
    compose_config, tmp_path
):
    config = compose_config(
        "env=gymnasium",
        "env.id=MountainCar-v0",
        "env.reward.terms_fn=hpo_rs.examples.mountain_car:energy",
        "++env.reward.weights.energy=10.0",
        "algo=ppo",
        "budget=smoke",
        "algo.n_steps=256",
        "algo.training_steps=11378",  # x0.09: 1,024 steps
        "algo.eval_every_steps=5689",  # every 512
        "seed=3",
        "compilation_cache_dir=null",
    )
    records = []
    for name in ("first", "second"):
        run(config, tmp_path / name, [])
        records.append(json.loads((tmp_path / name / "run_record.json").read_text()))
    first, second = (
        {
            **{k: v for k, v in r.items() if k not in TIMES},
            "policy": {k: v for k, v in r["policy"].items() if k not in ("sha256", "bytes")},
        }
        for r in records
    )
    assert first == second
    observations = np.random.default_rng(0).uniform(-1, 1, (64, 2)).astype(np.float32)
    actions = [load_policy(tmp_path / name)(observations) for name in ("first", "second")]
    np.testing.assert_array_equal(*actions)
    assert records[0]["env_steps"] == 1024 and len(records[0]["evaluations"]) == 2
    facts = records[0]["platform"]
    assert facts["cpu"] and facts["cpu_features"] and facts["python"] and facts["os"]
    assert "--xla_cpu_max_isa=AVX2" in facts["xla_flags"]  # the cap in force is recorded
