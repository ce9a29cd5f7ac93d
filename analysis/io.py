"""Readers: our tidy evaluation table, the published CSVs (one adapter), incumbents, landscapes.

Python-literal cells of the published files are parsed with `ast.literal_eval`, never `eval`.
"""

from __future__ import annotations

import ast
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.schema import ALL_COLUMNS, CELL_KEYS, InputTableError, Source, validate

log = logging.getLogger(__name__)

PUBLISHED_EVALUATIONS = Path("optimisation_experiments") / "optimisation_evaluation_results.csv"
PUBLISHED_INCUMBENTS = Path("optimisation_experiments") / "optimisation_incumbent_data.csv"
PUBLISHED_LANDSCAPES = Path("landscape_analysis")
PUBLISHED_VERSION = "published:ADA-research/combined_hpo_and_reward_shaping@0012b92"
PUBLISHED_COLUMNS = (
    "algorithm",
    "suite",
    "environment",
    "single_obj",
    "hpo",
    "rpo",
    "optimisation_seed",
    "evaluation_seed",
    "final_mean_return",
    "final_std_return",
    "def_rew_mean_return",
    "def_rew_std_return",
    "config",
)
# The study's task objectives: landing time is minimised, every other o_goal maximised.
PUBLISHED_DIRECTIONS = {
    "lunar": "minimize",
    "ant": "maximize",
    "humanoid": "maximize",
    "wipe": "maximize",
}
PUBLISHED_EPISODES = 128


def read_csv(path: Path, **options: Any) -> pd.DataFrame:
    """`pandas.read_csv`, with an empty, binary or unparsable file as an InputTableError."""
    try:
        table: pd.DataFrame = pd.read_csv(path, **options)
    except pd.errors.EmptyDataError:
        raise InputTableError(f"{path}: the file is empty (no header line)") from None
    except UnicodeDecodeError as err:
        raise InputTableError(
            f"{path}: not a text CSV (byte {err.start} is not UTF-8); is it the right file?"
        ) from None
    except pd.errors.ParserError as err:
        raise InputTableError(f"{path}: not a CSV table ({str(err).strip()})") from None
    return table


def _literal(text: Any, source: Source, row: int, column: str) -> Any:
    try:
        return ast.literal_eval(str(text))
    except (ValueError, SyntaxError) as err:
        raise InputTableError(
            f"{source.path}, line {row + source.row_offset}, column `{column}`: "
            f"not a Python literal ({err})"
        ) from err


def read_published_evaluations(path: Path) -> pd.DataFrame:
    """Map the published `optimisation_evaluation_results.csv` onto the tidy schema.

    Every row is kept as given (duplicated seeds, negative stds and duplicated baselines
    included); `config` becomes `config_json`.

    Raises:
        InputTableError: for a missing column, an unparsable config, or any schema violation.
    """
    source = Source(str(path))
    raw = read_csv(path, dtype={"single_obj": str})
    missing = [c for c in PUBLISHED_COLUMNS if c not in raw.columns]
    if missing:
        raise InputTableError(f"{path}, column `{missing[0]}`: missing column(s) {missing}")
    unknown = ~raw["environment"].isin(PUBLISHED_DIRECTIONS)
    if unknown.any():
        row = int(unknown.to_numpy().nonzero()[0][0])
        raise InputTableError(
            f"{path}, line {row + 2}, column `environment`: unknown label "
            f"{raw['environment'].iloc[row]!r}; allowed: {', '.join(PUBLISHED_DIRECTIONS)}"
        )
    single = raw["single_obj"].map({"True": "single", "False": "multi"})
    if single.isna().any():
        row = int(single.isna().to_numpy().nonzero()[0][0])
        raise InputTableError(
            f"{path}, line {row + 2}, column `single_obj`: expected True or False, "
            f"got {raw['single_obj'].iloc[row]!r}"
        )
    configs = [
        json.dumps(_literal(c, source, i, "config"), sort_keys=True)
        for i, c in enumerate(raw["config"])
    ]
    tidy = pd.DataFrame(
        {
            "environment": raw["environment"],
            "algorithm": raw["algorithm"],
            "objective": single,
            "hpo": raw["hpo"],
            "rpo": raw["rpo"],
            "direction": raw["environment"].map(PUBLISHED_DIRECTIONS),
            "optimisation_seed": raw["optimisation_seed"],
            "evaluation_seed": raw["evaluation_seed"],
            "o_goal_mean": raw["final_mean_return"],
            "o_goal_std": raw["final_std_return"],
            "default_return_mean": raw["def_rew_mean_return"],
            "default_return_std": raw["def_rew_std_return"],
            "n_episodes": PUBLISHED_EPISODES,
            "config_json": configs,
            "code_version": PUBLISHED_VERSION,
        }
    )
    return validate(tidy, source, as_published=True)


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
                    "direction": trial["direction"],
                    "cost": trial["cost"],
                    "seed": seed if not isinstance(seed, list) else None,
                    "seed_value": value,
                }
            )
    return pd.DataFrame(rows)


def read_evaluations(path: Path) -> pd.DataFrame:
    """Read an evaluation table: a campaign folder, ours (tidy CSV), or the published CSV.

    A folder is read as a campaign (its manifest entries and records) when it has entries,
    else searched for `evaluations.csv` and then for the published layout
    (`optimisation_experiments/optimisation_evaluation_results.csv`).

    Raises:
        FileNotFoundError: when nothing readable is there.
        InputTableError: for malformed content.
    """
    if path.is_dir():
        if next(path.rglob(CAMPAIGN_ENTRY), None) is not None:
            return read_campaign(path)
        for candidate in (path / "evaluations.csv", path / PUBLISHED_EVALUATIONS):
            if candidate.is_file():
                return read_evaluations(candidate)
        raise FileNotFoundError(f"{path} holds neither evaluations.csv nor {PUBLISHED_EVALUATIONS}")
    header = read_csv(path, nrows=0).columns
    if "single_obj" in header:
        return read_published_evaluations(path)
    return validate(read_csv(path), Source(str(path)))


def published_root(path: Path) -> Path | None:
    """The folder of the published data layout that `path` points into, if any."""
    for candidate in (path, *path.parents):
        if (candidate / PUBLISHED_EVALUATIONS).is_file():
            return candidate
    return None


def read_incumbents(path: Path, directions: dict[str, str] | None = None) -> pd.DataFrame:
    """Incumbent trajectories, one row per (run, optimisation step), in the objective's own sign.

    The published header repeats names (a merge artefact), so columns are read by position:
    0 algorithm, 2 environment, 3 single_obj, 4 hpo, 5 rpo, 7 optimisation_seed,
    11 final_config, 12 incumbent_performance. Values are stored with a maximisation sign
    (LunarLander's are negative landing times); minimised objectives are negated back. An
    incumbent never gets worse, so a stored trajectory must be non-decreasing; one that only
    decreases was stored with the opposite sign (PPO-Ant multi-objective dehb/dehb runs 2 and 3
    in the published file; its README names seeds 4 and 5) and is negated, flagged in
    `sign_corrected` and logged.

    Raises:
        InputTableError: for too few columns or an unparsable trajectory.
    """
    directions = directions or PUBLISHED_DIRECTIONS
    source = Source(str(path))
    raw = read_csv(path, header=None, skiprows=1, dtype=str)
    if raw.shape[1] < 13:
        raise InputTableError(
            f"{path}, column 13: expected 13 columns by position, found {raw.shape[1]}"
        )
    rows = []
    for i, r in raw.iterrows():
        row = int(str(i))
        env = r[2]
        if env not in directions:
            raise InputTableError(
                f"{path}, line {row + 2}, column `environment`: unknown label {env!r}"
            )
        values = np.asarray(_literal(r[12], source, row, "incumbent_performance"), dtype=float)
        steps = np.diff(values)
        flipped = bool(steps.size and (steps <= 0).all() and (steps < 0).any())
        if flipped:
            log.warning(
                "%s line %d (%s %s %s/%s run %s): incumbent trajectory only decreases "
                "under the stored maximisation sign; negated",
                path,
                row + 2,
                r[0],
                env,
                r[4],
                r[5],
                r[7],
            )
            values = -values
        sign = -1.0 if directions[env] == "minimize" else 1.0
        objective_values = sign * values
        for step, value in enumerate(objective_values):
            rows.append(
                {
                    "environment": env,
                    "algorithm": r[0],
                    "objective": {"True": "single", "False": "multi"}[r[3]],
                    "hpo": r[4],
                    "rpo": r[5],
                    "optimisation_seed": int(float(r[7])),
                    "step": step,
                    "incumbent_value": float(value),
                    "sign_corrected": flipped,
                }
            )
    return pd.DataFrame(rows)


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


def read_incumbent_table(path: Path) -> pd.DataFrame:
    """Our campaign's tidy incumbent table (`incumbents.csv`): already in the objective's sign.

    Raises:
        InputTableError: naming the first missing column.
    """
    df = read_csv(path)
    missing = [c for c in INCUMBENT_COLUMNS if c not in df.columns]
    if missing:
        raise InputTableError(
            f"{path}, column `{missing[0]}`: missing; expected {', '.join(INCUMBENT_COLUMNS)}"
        )
    return df


LANDSCAPE_COLUMNS = ("hyperparameter", "weight", "hp_value", "weight_value", "seed", "o_goal")


def read_landscape(path: Path) -> pd.DataFrame:
    """A landscape grid, one row per (hyperparameter value, weight value, seed).

    Ours (launchers.landscape) is already long (LANDSCAPE_COLUMNS); the published layout
    (`<hp>,<weight>,final_mean_return`, the last a Python-literal list of per-seed means) is
    unfolded here, its seeds numbered by position.

    Raises:
        InputTableError: for a wrong header, a non-number or an unparsable list.
    """
    source = Source(str(path))
    raw = read_csv(path)
    if tuple(raw.columns) == LANDSCAPE_COLUMNS:
        for column in LANDSCAPE_COLUMNS[2:]:
            bad = pd.to_numeric(raw[column], errors="coerce").isna()
            if bad.any():
                row = int(bad.to_numpy().nonzero()[0][0])
                raise InputTableError(f"{path}, line {row + 2}, column `{column}`: not a number")
        return raw.astype({"hp_value": float, "weight_value": float, "seed": int, "o_goal": float})
    if raw.shape[1] != 3 or raw.columns[2] != "final_mean_return":
        raise InputTableError(
            f"{path}, column `final_mean_return`: expected `<hp>,<weight>,final_mean_return` "
            f"(the published layout) or {', '.join(LANDSCAPE_COLUMNS)}"
        )
    hp, weight = raw.columns[0], raw.columns[1]
    rows = []
    for i, r in raw.iterrows():
        for seed, value in enumerate(
            _literal(r["final_mean_return"], source, int(str(i)), "final_mean_return")
        ):
            rows.append(
                {
                    "hyperparameter": hp,
                    "weight": weight,
                    "hp_value": float(r[hp]),
                    "weight_value": float(r[weight]),
                    "seed": seed,
                    "o_goal": float(value),
                }
            )
    return pd.DataFrame(rows)
