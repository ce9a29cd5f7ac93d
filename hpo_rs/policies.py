"""Saved policies: load one from a job folder, re-evaluate it, render its episodes.

A training writes its selected policy beside its record (`save_policy`): SBX the model file
SB3 loads, Brax upstream's checkpoint zipped. Here it comes back through its
trainer's reader (`hpo_rs.algos.registry`) as a batched, deterministic policy (`load_policy`),
is re-evaluated on the record's own final seeds (`reevaluate`: the recorded o_goal; SBX
exactly, Brax to float tolerance) and rendered (`play`: Gymnasium frames to a GIF through
imageio, Brax states to the HTML viewer of `brax.io.html`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Any

from hpo_rs.algos.base import SavedPolicy, TrainResult
from hpo_rs.algos.registry import trainer_entry
from hpo_rs.evaluation import EpisodeBatch, PolicyFn
from hpo_rs.files import atomic_path
from hpo_rs.records import RECORD_NAME
from hpo_rs.spec import RunSpec


class PolicyError(ValueError):
    """A job folder without a usable policy; the message says why."""


POLICY_NAME = "policy.zip"


def save_policy(result: TrainResult, output_dir: Path) -> dict[str, Any] | None:
    """Write the selected policy beside the record, atomically; its entry in the record.

    None where the trainer saves none. The checksum lets a reader
    (`hpo_rs.load_policy`) refuse a file that is not the one this record describes.
    """
    if result.save_policy is None:
        return None
    path = output_dir / POLICY_NAME
    save = result.save_policy
    with atomic_path(path, suffix=".zip") as tmp:
        policy_format = save(tmp)
    data = path.read_bytes()
    return {
        "file": POLICY_NAME,
        "format": policy_format,
        "sha256": hashlib.sha256(data).hexdigest(),
        "bytes": len(data),
        "env_steps": result.selected.env_steps,  # the selected checkpoint's
    }


def _record(job_dir: Path) -> dict[str, Any]:
    path = job_dir / RECORD_NAME
    if not path.is_file():
        raise PolicyError(f"{job_dir}: no {RECORD_NAME}; give a training's job folder")
    record: dict[str, Any] = json.loads(path.read_text())
    if record.get("status", "ok") != "ok":
        raise PolicyError(f"{job_dir}: the training did not finish ({record.get('status')})")
    if not record.get("policy"):
        raise PolicyError(
            f"{job_dir}: the record names no policy file (trained with save_policy=false, "
            "or before policies were kept)"
        )
    return record


def run_spec(record: dict[str, Any]) -> RunSpec:
    """The run spec of a record's resolved config."""
    from hpo_rs.run import prepare

    return prepare(dict(record["config"]))


def _saved(job_dir: Path, record: dict[str, Any]) -> SavedPolicy:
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
    spec = run_spec(record)
    saved = trainer_entry(spec.env.trainer).load_policy(data, spec)
    if entry["format"] != saved.format:
        raise PolicyError(
            f"{path}: a {entry['format']!r} policy; the {spec.env.trainer} trainer reads "
            f"{saved.format!r}"
        )
    return saved


def load_policy(job_dir: str | Path) -> PolicyFn:
    """The selected policy of a training: observations (P, ...) -> deterministic actions.

    Raises:
        PolicyError: for a folder without a finished record or policy, or a policy file whose
            checksum is not the record's.
    """
    job_dir = Path(job_dir)
    return _saved(job_dir, _record(job_dir)).act


def reevaluate(job_dir: str | Path) -> EpisodeBatch:
    """The saved policy on the record's final evaluation seeds, as the training evaluated it."""
    job_dir = Path(job_dir)
    record = _record(job_dir)
    return _saved(job_dir, record).evaluate(tuple(record["final_evaluation_seeds"]))


def play(
    job_dir: str | Path,
    out: str | Path | None = None,
    episodes: int = 1,
    fps: int = 30,
    downsample: int = 1,
) -> tuple[Path, list[str]]:
    """Render the first `episodes` episodes of the record's final evaluation.

    Gymnasium envs go to a GIF, Brax envs to an HTML viewer (`out` defaults to
    `episode.gif` or `episode.html` in the working folder and must end in that suffix).

    Returns:
        Where it wrote, and one line per episode: its o_goal and default-shaped return beside
        the record's. A Gymnasium episode replays the evaluated one exactly; a Brax episode
        starts from the same state but its physics is recomputed by another program, whose
        float32 results can drift from the evaluated episode's (`reevaluate` reproduces
        those).

    Raises:
        PolicyError: for a folder without a policy, or an `out` of the other kind.
    """
    job_dir = Path(job_dir)
    record = _record(job_dir)
    saved = _saved(job_dir, record)
    path = Path(out) if out is not None else Path(f"episode{saved.render_suffix}")
    if path.suffix != saved.render_suffix:
        raise PolicyError(
            f"`--out {path}`: this training's episodes render to a {saved.render_suffix} file"
        )
    seeds = tuple(record["final_evaluation_seeds"])
    shown = saved.render(seeds, min(episodes, len(seeds)), path, fps, downsample)
    recorded = record["final_evaluation"]
    lines = [
        f"episode {i + 1} (reset seed {seeds[i]}): o_goal {shown.o_goal[i]:.4g}, "
        f"default-shaped return {shown.default_return[i]:.4g} after {shown.length[i]} steps "
        f"(recorded: {recorded['o_goal'][i]:.4g}, {recorded['default_return'][i]:.4g} after "
        f"{recorded['length'][i]} steps)"
        for i in range(shown.n_episodes)
    ]
    return path, lines


def main(argv: list[str]) -> int:
    """`python -m hpo_rs play <job dir> [--out episode.gif|episode.html]`."""
    parser = argparse.ArgumentParser(
        prog="python -m hpo_rs play",
        description="Render episodes of a training's saved policy: a GIF of a Gymnasium env, "
        "Brax's HTML viewer of a Brax env.",
    )
    parser.add_argument("job_dir", type=Path, help="a training's folder (run_record.json)")
    parser.add_argument(
        "--out", type=Path, default=None, help="episode.gif (Gymnasium) or episode.html (Brax)"
    )
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--fps", type=int, default=30)
    parser.add_argument("--downsample", type=int, default=1, help="keep every n-th pixel")
    args = parser.parse_args(argv)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # rgb_array rendering needs no screen
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    try:
        out, lines = play(args.job_dir, args.out, args.episodes, args.fps, args.downsample)
    except PolicyError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    sys.stdout.write("".join(f"{line}\n" for line in lines) + f"wrote {out}\n")
    return 0
