"""Readers of what our own runs write: a campaign folder's manifest and records, a sweep's trials.

The published data's adapter and the tables' readers are in `analysis.io`, which re-exports
these (`read_evaluations` reads a campaign folder through `read_campaign`).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.schema import ALL_COLUMNS, CELL_KEYS, InputTableError, Source, validate

log = logging.getLogger("analysis.io")  # one logger for the readers

INCUMBENT_COLUMNS = (
    "environment",
    "algorithm",
    "objective",
    "hpo",
    "rpo",
    "optimisation_seed",
    "step",
    "incumbent_value",
)


CAMPAIGN_ENTRY = "campaign_entry.json"
"""A campaign's manifest entry, one per training and per sweep folder (launchers.campaign)."""
RECORD_NAME = "run_record.json"


def campaign_entries(folder: Path) -> list[tuple[Path, dict[str, Any]]]:
    """Every manifest entry under a campaign folder, with the folder it describes."""
    entries = []
    for path in sorted(folder.rglob(CAMPAIGN_ENTRY)):
        try:
            entries.append((path.parent, json.loads(path.read_text())))
        except json.JSONDecodeError as err:
            raise InputTableError(f"{path}: not a campaign entry ({err})") from err
    return entries


def _cell(entry: dict[str, Any], path: Path) -> dict[str, Any]:
    try:
        return {key: entry[key] for key in (*CELL_KEYS, "optimisation_seed")}
    except KeyError as err:
        raise InputTableError(f"{path / CAMPAIGN_ENTRY}: missing key {err}") from err


def _tidy_row(
    entry: dict[str, Any], record: dict[str, Any], path: Path, root: Path | None = None
) -> dict[str, Any]:
    """One tidy row: the entry's cell and seeds, the record's results (one place for both).

    `policy`: the trained policy's file beside the record (relative to `root`, the campaign
    folder), where the training kept one.
    """
    config = record.get("config", {})
    kept = record.get("policy") or {}
    policy = path / kept["file"] if kept.get("file") else None
    if policy is not None and root is not None and policy.is_relative_to(root):
        policy = policy.relative_to(root)
    try:
        return {
            **_cell(entry, path),
            "direction": record["direction"],
            "evaluation_seed": entry["evaluation_seed"],
            "o_goal_mean": record["o_goal_mean"],
            "o_goal_std": record["o_goal_std"],
            "default_return_mean": record["default_return_mean"],
            "default_return_std": record["default_return_std"],
            "budget": record["budget_steps"],
            "n_episodes": record["n_episodes"],
            "env_steps": record["env_steps"],
            "wall_s": record["wall_s"],
            "config_json": json.dumps(config, sort_keys=True),
            "code_version": record.get("git_revision") or "",
            "policy": "" if policy is None else str(policy),
            # Brax SAC's reward scaling (Table 4): set by conf/reward_scaling, absent elsewhere
            "scaling": config.get("env", {}).get("reward", {}).get("scaling"),
        }
    except KeyError as err:
        raise InputTableError(f"{path / RECORD_NAME}: missing field {err}") from err


def read_campaign(folder: Path, allow_empty: bool = False) -> pd.DataFrame:
    """The tidy evaluation table of a campaign folder: its manifest entries and run records.

    Trainings without a record yet (running, failed) and records of refused configurations
    are left out and counted in the log; the table is validated like any other input.

    Raises:
        InputTableError: for a malformed entry or record, or when no training has finished.
    """
    rows, missing, refused = [], 0, 0
    for where, entry in campaign_entries(folder):
        if entry.get("kind") != "training":
            continue
        path = where / entry.get("record", RECORD_NAME)
        if not path.is_file():
            missing += 1
            continue
        record = json.loads(path.read_text())
        if record.get("status", "ok") != "ok":
            refused += 1
            continue
        rows.append(_tidy_row(entry, record, where, folder))
    log.info(
        "%s: %d finished trainings, %d without a record, %d refused",
        folder,
        len(rows),
        missing,
        refused,
    )
    if not rows and allow_empty:
        return pd.DataFrame(columns=list(ALL_COLUMNS))
    table = pd.DataFrame(rows)
    if "scaling" in table.columns and table["scaling"].isna().all():
        table = table.drop(columns="scaling")
    return validate(table, Source(str(folder / CAMPAIGN_ENTRY)))


def incumbent_curve(sweep_dir: Path) -> list[float]:
    """A sweep's incumbent value (task units) after each finished trial, from its first one."""
    n_trials = len((sweep_dir / "trials.jsonl").read_text().splitlines())
    changes = [
        json.loads(line) for line in (sweep_dir / "incumbent.jsonl").read_text().splitlines()
    ]
    curve: list[float] = []
    current: float | None = None
    pending = iter(changes)  # in the order the sweeper found them: n_trials increases
    change = next(pending, None)
    for step in range(1, n_trials + 1):
        while change is not None and change["n_trials"] <= step:
            current = float(change["value"])
            change = next(pending, None)
        if current is not None:
            curve.append(current)
    return curve


def read_campaign_incumbents(folder: Path) -> pd.DataFrame:
    """The incumbent curves of a campaign folder's finished sweeps, one row per step."""
    rows = [
        {**_cell(entry, where), "step": step, "incumbent_value": value}
        for where, entry in campaign_entries(folder)
        if entry.get("kind") == "sweep" and (where / "optimization_results.yaml").is_file()
        for step, value in enumerate(incumbent_curve(where))
    ]
    return pd.DataFrame(rows, columns=list(INCUMBENT_COLUMNS))


def sweep_full_budget(sweep_dir: Path) -> int | None:
    """The sweep's full budget, from its journal's header (None: no readable header)."""
    path = sweep_dir / "sweeper_events.jsonl"
    if not path.is_file():
        return None
    with path.open() as journal:
        first = journal.readline()
    try:
        header = json.loads(first)
        return int(header["sweep"]["budgets"][-1])
    except (json.JSONDecodeError, KeyError, IndexError, TypeError, ValueError):
        return None


def read_sweep(sweep_dir: Path) -> pd.DataFrame:
    """A sweep's finished trials (`trials.jsonl`), one row per (trial, seed), in tell order.

    Readable while the sweep runs: a last line still being written is left out.

    Raises:
        FileNotFoundError: when the folder holds no trials.jsonl.
        InputTableError: for a damaged line other than the last.
    """
    path = sweep_dir / "trials.jsonl"
    if not path.is_file():
        raise FileNotFoundError(f"{sweep_dir} holds no trials.jsonl: is it a sweep folder?")
    lines = path.read_text().splitlines()
    rows = []
    for number, line in enumerate(lines, start=1):
        try:
            trial = json.loads(line)
        except json.JSONDecodeError as err:
            if number == len(lines):
                break  # being written
            raise InputTableError(f"{path}, line {number}: not a trial record ({err})") from err
        seeds = trial["seeds"] or [None]
        values = trial["seed_values"] or [None] * len(seeds)
        for seed, value in zip(seeds, values, strict=False):
            rows.append(
                {
                    "trial_id": trial["trial_id"],
                    "bracket": trial["bracket"],
                    "rung": trial["rung"],
                    "budget": trial["budget"],
                    "status": trial["status"],
                    "value": trial["value"],
                    # what the optimiser was told, minimised (a failure: the worst seen)
                    "fitness": trial.get("fitness"),
                    "direction": trial["direction"],
                    "cost": trial["cost"],
                    "seed": seed if not isinstance(seed, list) else None,
                    "seed_value": value,
                }
            )
    return pd.DataFrame(rows)
