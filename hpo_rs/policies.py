"""Saved policies: load one from a job folder, re-evaluate it, render its episodes.

A training writes its selected policy beside its record (`hpo_rs.records.save_policy`). Here
it comes back as a batched, deterministic policy (`load_policy`), is re-evaluated on the
record's own fresh seeds (`reevaluate`: the recorded o_goal, exactly), and `play` renders
episodes of it to a GIF through Gymnasium's `rgb_array` rendering and imageio.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from hpo_rs.evaluation import O_GOAL_INFO_KEY, EpisodeBatch, PolicyFn, evaluate_episodes
from hpo_rs.records import RECORD_NAME
from hpo_rs.spec import RunSpec


class PolicyError(ValueError):
    """A job folder without a usable policy; the message says why."""


def _record(job_dir: Path) -> dict[str, Any]:
    path = job_dir / RECORD_NAME
    if not path.is_file():
        raise PolicyError(f"{job_dir}: no {RECORD_NAME}; give a training's job folder")
    record: dict[str, Any] = json.loads(path.read_text())
    if record.get("status", "ok") != "ok":
        raise PolicyError(f"{job_dir}: the training did not finish ({record.get('status')})")
    if not record.get("policy"):
        raise PolicyError(
            f"{job_dir}: the record names no policy file (trained with save_policy=false, by "
            "a trainer that saves none yet (Brax), or before policies were kept)"
        )
    return record


def load_policy(job_dir: str | Path) -> PolicyFn:
    """The selected policy of a training: observations (P, ...) -> deterministic actions.

    Raises:
        PolicyError: for a folder without a finished record or policy, or a policy file whose
            checksum is not the record's.
    """
    job_dir = Path(job_dir)
    return _load(job_dir, _record(job_dir))


def _load(job_dir: Path, record: dict[str, Any]) -> PolicyFn:
    import sbx

    entry = record["policy"]
    path = job_dir / entry["file"]
    if not path.is_file():
        raise PolicyError(f"{path}: the policy file the record names is missing")
    data = path.read_bytes()  # read once: checked, then loaded
    digest = hashlib.sha256(data).hexdigest()
    if digest != entry["sha256"]:
        raise PolicyError(
            f"{path}: checksum {digest[:12]} is not the record's {entry['sha256'][:12]}"
        )
    algorithms: dict[str, Any] = {"ppo": sbx.PPO, "sac": sbx.SAC}
    model = algorithms[record["algorithm"]].load(io.BytesIO(data), device="cpu")
    return lambda obs: np.asarray(model.predict(obs, deterministic=True)[0])


def run_spec(record: dict[str, Any], **env_kwargs: Any) -> RunSpec:
    """The run spec of a record's resolved config (extra constructor arguments for the env)."""
    from hpo_rs.run import prepare

    config = dict(record["config"])
    if env_kwargs:
        env = dict(config["env"])
        env["kwargs"] = {**(env.get("kwargs") or {}), **env_kwargs}
        config["env"] = env
    return prepare(config)


def reevaluate(job_dir: str | Path) -> EpisodeBatch:
    """The saved policy on the record's final evaluation seeds, as the training evaluated it."""
    from hpo_rs.algos.sbx_trainer import pool_size
    from hpo_rs.envs import make_env

    job_dir = Path(job_dir)
    record = _record(job_dir)
    spec = run_spec(record)
    policy = _load(job_dir, record)
    envs = [make_env(spec.env, reward="canonical") for _ in range(pool_size(spec))]
    try:
        return evaluate_episodes(policy, envs, record["final_evaluation_seeds"])
    finally:
        for env in envs:
            env.close()


def play(
    job_dir: str | Path, out: str | Path, episodes: int = 1, fps: int = 30, downsample: int = 1
) -> list[str]:
    """Render `episodes` episodes of the saved policy (the record's first final seeds) to a GIF.

    Returns one line per episode: its o_goal and default-shaped return beside the record's.

    Raises:
        PolicyError: for a folder without a policy, or an env that cannot render here.
    """
    import imageio.v3 as iio

    from hpo_rs.envs import make_env

    job_dir = Path(job_dir)
    record = _record(job_dir)
    if record["spec"]["env"]["trainer"] != "sbx":
        raise PolicyError(f"{job_dir}: `play` renders Gymnasium envs (SBX trainings) only, so far")
    spec = run_spec(record, render_mode="rgb_array")
    policy = _load(job_dir, record)
    env = make_env(spec.env, reward="canonical")
    seeds = record["final_evaluation_seeds"][:episodes]
    frames, lines = [], []
    for i, seed in enumerate(seeds):
        obs, _ = env.reset(seed=int(seed))
        frames.append(env.render())
        total, done, info = 0.0, False, {}
        while not done:
            action = policy(np.asarray(obs)[None])[0]
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            frames.append(env.render())
            done = terminated or truncated
        recorded = record["final_evaluation"]
        lines.append(
            f"episode {i + 1} (reset seed {seed}): o_goal {float(info[O_GOAL_INFO_KEY]):.4g}, "
            f"default-shaped return {total:.4g} (recorded: {recorded['o_goal'][i]:.4g}, "
            f"{recorded['default_return'][i]:.4g})"
        )
    env.close()
    iio.imwrite(
        Path(out), np.stack(frames)[:, ::downsample, ::downsample], duration=1000 / fps, loop=0
    )
    return lines


def main(argv: list[str]) -> int:
    """`python -m hpo_rs play <job dir> --out episode.gif`."""
    parser = argparse.ArgumentParser(
        prog="python -m hpo_rs play",
        description="Render episodes of a training's saved policy to a GIF.",
    )
    parser.add_argument("job_dir", type=Path, help="a training's folder (run_record.json)")
    parser.add_argument("--out", type=Path, default=Path("episode.gif"))
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--fps", type=int, default=30)
    parser.add_argument("--downsample", type=int, default=1, help="keep every n-th pixel")
    args = parser.parse_args(argv)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # rgb_array rendering needs no screen
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    try:
        lines = play(args.job_dir, args.out, args.episodes, args.fps, args.downsample)
    except PolicyError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    sys.stdout.write("".join(f"{line}\n" for line in lines) + f"wrote {args.out}\n")
    return 0
