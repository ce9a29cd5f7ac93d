"""A sweep as an Optuna study, for optuna-dashboard's history, parallel coordinates and importance.

`python -m analysis optuna <sweep dir> --storage sqlite:///sweep.db` (`--follow` keeps a live
sweep's export current until it ends, and says how). Read from the sweep's own files:
`search_space.json` (the space in ConfigSpace's serialisation) for the distributions,
`trials.jsonl` for the trials, `sweeper_events.jsonl` for whether the sweep stopped, and its
`.lock` (the line naming its driver) for whether that driver still runs.

Each hpo-rs trial (one configuration at one budget) is one Optuna trial: its value in the
task's own units and direction, the budget as its one intermediate value's step (so the
dashboard's intermediate-values plot shows the rungs), seeds, per-seed values, cost, bracket,
rung and errors as user attributes. Failed and infeasible trials are FAIL trials with their
errors. Exporting again adds only the trials the study lacks (`hpo_rs_trial_id`), so a
follower can stop and start at will.

Optuna is the optional extra `optuna` (`make install EXTRAS=...,optuna`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import socket
import time
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

SPACE_FILE = "search_space.json"
TRIALS_FILE = "trials.jsonl"
EVENTS_FILE = "sweeper_events.jsonl"
LOCK_FILE = ".lock"  # the driver's: one line naming it while it runs
TRIAL_ID_ATTR = "hpo_rs_trial_id"
SWEEP_DIR_ATTR = "sweep_dir"  # the study's: the one sweep folder its trials come from


class ExportError(ValueError):
    """The folder is no sweep, or its study cannot take it; the message says which."""


def _optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise ExportError(
            "the Optuna export needs optuna: make install EXTRAS=brax,robosuite,wandb,dev,optuna"
        ) from None
    return optuna


def distributions(space: dict[str, Any]) -> dict[str, Any]:
    """Optuna distributions of a ConfigSpace serialisation (`to_serialized_dict`)."""
    optuna = _optuna()
    dist = optuna.distributions
    out: dict[str, Any] = {}
    for hp in space["hyperparameters"]:
        kind, name = hp["type"], hp["name"]
        if kind == "uniform_float":
            out[name] = dist.FloatDistribution(hp["lower"], hp["upper"], log=hp["log"])
        elif kind == "uniform_int":
            out[name] = dist.IntDistribution(hp["lower"], hp["upper"], log=hp["log"])
        elif kind in ("categorical", "ordinal"):
            choices = hp["choices"] if "choices" in hp else hp["sequence"]
            out[name] = dist.CategoricalDistribution(choices)
        elif kind == "constant":
            out[name] = dist.CategoricalDistribution([hp["value"]])
        else:
            raise ExportError(
                f"{SPACE_FILE}: parameter `{name}` of type {kind!r} has no Optuna distribution"
            )
    return out


def _read_trials(sweep_dir: Path) -> list[dict[str, Any]]:
    """Complete lines of trials.jsonl (a line being written is not one yet)."""
    path = sweep_dir / TRIALS_FILE
    if not path.is_file():
        return []
    lines = path.read_text().splitlines(keepends=True)
    return [json.loads(line) for line in lines if line.endswith("\n") and line.strip()]


def _ended(sweep_dir: Path) -> str | None:
    """How the sweep ended, or None while a driver may still add trials.

    Its journal's last event is a stop (finished, stopped on a signal, aborted), or no driver
    holds its lock any more (killed with -9: no stop was written).
    """
    path = sweep_dir / EVENTS_FILE
    if not path.is_file():
        return None
    lines = path.read_bytes().splitlines()
    try:
        last = json.loads(lines[-1]) if lines else {}
    except json.JSONDecodeError:
        last = {}  # a line being written, or one torn by a killed driver
    if last.get("type") == "stop":
        reason = last.get("reason")
        return "the sweep finished" if reason is None else f"the sweep stopped ({reason})"
    gone = _driver_gone(sweep_dir / LOCK_FILE)
    return None if gone is None else f"the sweep ended without a stop: {gone}"


def _driver_gone(lock: Path) -> str | None:
    """Why no driver holds the sweep's lock any more, or None while one may.

    Read only, never locked (so a driver starting now is never refused): empty, no driver
    holds it; naming (`pid <pid> on <host> since ...`) a process of this host that no longer
    exists, its driver was killed. A holder on another host cannot be seen from here.
    """
    if not lock.is_file():
        return None  # no driver has started yet
    holder = lock.read_text().strip()
    if not holder:
        return "no driver holds the sweep's lock"
    words = holder.split()
    if len(words) < 4 or words[0] != "pid" or not words[1].isdigit() or words[2] != "on":
        return None
    if words[3] != socket.gethostname():
        return None
    try:
        os.kill(int(words[1]), 0)
    except ProcessLookupError:
        return f"its driver ({holder}) is gone: killed, without a stop in its journal"
    except PermissionError:
        return None  # alive, another user's
    return None


def _frozen_trial(record: dict[str, Any], space: dict[str, Any]) -> Any:
    optuna = _optuna()
    config = record["config"]
    params = {name: config[name] for name in space if name in config}
    attrs = {
        TRIAL_ID_ATTR: record["trial_id"],
        "budget": record["budget"],
        "bracket": record["bracket"],
        "rung": record["rung"],
        "status": record["status"],
        "seeds": record["seeds"],
        "seed_values": record["seed_values"],
        "cost_env_steps": record["cost"],
        "retries": record["retries"],
        "errors": record["errors"],
        "job_dirs": record["job_dirs"],
        **{f"drawn:{k}": v for k, v in config.items() if k not in space},
    }
    value = record["value"]
    ok = record["status"] == "ok" and value is not None and math.isfinite(value)
    return optuna.trial.create_trial(
        state=optuna.trial.TrialState.COMPLETE if ok else optuna.trial.TrialState.FAIL,
        value=value if ok else None,
        params=params,
        # a conditional space's inactive parameters are in neither (Optuna wants them equal)
        distributions={name: space[name] for name in params},
        user_attrs=attrs,
        intermediate_values={int(record["budget"]): value} if ok else None,
    )


def export(sweep_dir: Path, storage: str, study_name: str | None = None) -> tuple[Any, int]:
    """Add the sweep's trials the study lacks; the study and how many were added.

    Raises:
        ExportError: no sweep there, or the study exists with another direction or holds
            another sweep's trials (trial ids are a sweep's own: two sweeps would mix).
    """
    optuna = _optuna()
    space_path = sweep_dir / SPACE_FILE
    if not space_path.is_file():
        raise ExportError(
            f"{sweep_dir} holds no {SPACE_FILE}: not a sweep dir, or one written before the "
            "sweeper kept its space there (resume it once to write it)"
        )
    space = distributions(json.loads(space_path.read_text()))
    records = _read_trials(sweep_dir)
    directions = {r["direction"] for r in records} or {"minimize"}
    if len(directions) > 1:
        raise ExportError(f"{sweep_dir / TRIALS_FILE}: trials of both directions {directions}")
    (direction,) = directions
    frozen = {r["trial_id"]: _frozen_trial(r, space) for r in records}  # before any study
    name = study_name or sweep_dir.resolve().name
    study = optuna.create_study(
        storage=storage, study_name=name, direction=direction, load_if_exists=True
    )
    if study.direction.name.lower() != direction:
        raise ExportError(
            f"study {name!r} in {storage} is {study.direction.name.lower()}d, the sweep "
            f"{direction}s: give another --study-name"
        )
    here = str(sweep_dir.resolve())
    owner = study.user_attrs.get(SWEEP_DIR_ATTR)
    existing = study.get_trials(deepcopy=False)
    if owner != here and (owner is not None or existing):
        holds = f"the sweep {owner}" if owner else f"{len(existing)} trial(s) of no sweep"
        raise ExportError(
            f"study {name!r} in {storage} holds {holds}, not {here}: its trial ids would "
            "mix two sweeps; give another --study-name (nothing was exported)"
        )
    study.set_user_attr(SWEEP_DIR_ATTR, here)  # before any trial: the study is this sweep's
    have = {t.user_attrs.get(TRIAL_ID_ATTR) for t in existing}
    new = [trial for trial_id, trial in frozen.items() if trial_id not in have]
    study.add_trials(new)
    return study, len(new)


def follow(sweep_dir: Path, storage: str, study_name: str | None, poll_s: float = 5.0) -> int:
    """Export until the sweep ends (`_ended`), then say how it ended; trials exported."""
    total = 0
    while True:
        ended = _ended(sweep_dir)  # read first: no trial told before it is missed
        _, added = export(sweep_dir, storage, study_name)
        total += added
        if added:
            log.info("exported %d more trial(s), %d since the start", added, total)
        if ended:
            log.info("%s: following ends", ended)
            return total
        time.sleep(poll_s)
