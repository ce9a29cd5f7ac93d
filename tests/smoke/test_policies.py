"""Saved policies: written beside the record, loaded back exactly, rendered to a GIF."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from hpo_rs import load_policy
from hpo_rs.policies import PolicyError, reevaluate
from hpo_rs.run import run

TINY_PPO = (
    "algo=ppo",
    "budget=smoke",
    "algo.n_steps=256",
    "algo.training_steps=11378",  # x0.09: 1,024 steps
    "algo.eval_every_steps=5689",  # every 512
    "compilation_cache_dir=null",
)


@pytest.fixture
def trained(compose_config, tmp_path):
    config = compose_config(
        "env=gymnasium",
        "env.id=MountainCar-v0",
        "env.reward.terms_fn=hpo_rs.examples.mountain_car:energy",
        "++env.reward.weights.energy=10.0",
        "env.max_episode_steps=60",
        *TINY_PPO,
    )
    run(config, tmp_path / "job", [])
    return tmp_path / "job"


@pytest.mark.slow
def test_the_selected_policy_is_saved_and_reproduces_the_recorded_evaluation(trained, tmp_path):
    record = json.loads((trained / "run_record.json").read_text())
    entry = record["policy"]
    assert (trained / entry["file"]).stat().st_size == entry["bytes"] > 0
    assert entry["env_steps"] == record["selected_checkpoint"]["env_steps"]
    episodes = reevaluate(trained)
    assert episodes.o_goal.tolist() == record["final_evaluation"]["o_goal"]  # exactly
    assert episodes.default_return.tolist() == record["final_evaluation"]["default_return"]
    policy = load_policy(trained)
    actions = policy(np.zeros((3, 2), dtype=np.float32))
    assert actions.shape == (3,) and set(actions.tolist()) <= {0, 1, 2}

    out = tmp_path / "x.gif"
    done = subprocess.run(
        [sys.executable, "-m", "hpo_rs", "play", str(trained), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"o_goal {record['final_evaluation']['o_goal'][0]:.4g}" in done.stdout
    import imageio.v3 as iio

    frames = iio.imread(out, index=None)
    # reset + each step (Pillow's GIF writer merges consecutive identical frames)
    assert 1 < frames.shape[0] <= record["final_evaluation"]["length"][0] + 1
    assert frames.std() > 0 and np.abs(frames[-1].astype(int) - frames[0]).sum() > 0  # it moves

    (trained / entry["file"]).write_bytes(b"not the policy")
    with pytest.raises(PolicyError, match="checksum"):
        load_policy(trained)


@pytest.mark.slow
def test_no_policy_file_with_save_policy_false(compose_config, tmp_path):
    config = compose_config(
        "env=gymnasium",
        "env.id=MountainCar-v0",
        "env.reward.terms_fn=hpo_rs.examples.mountain_car:energy",
        *TINY_PPO,
        "save_policy=false",
    )
    run(config, tmp_path / "job", [])
    record = json.loads((tmp_path / "job" / "run_record.json").read_text())
    assert record["policy"] is None and not (tmp_path / "job" / "policy.zip").exists()
    with pytest.raises(PolicyError, match="save_policy=false"):
        load_policy(tmp_path / "job")
