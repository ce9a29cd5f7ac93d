"""Readers: our tidy evaluation table, the published CSVs (one adapter), incumbents, landscapes.

A campaign folder's and a sweep's own files are read by `analysis.campaign_io` (re-exported).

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

from analysis.campaign_io import CAMPAIGN_ENTRY as CAMPAIGN_ENTRY
from analysis.campaign_io import INCUMBENT_COLUMNS as INCUMBENT_COLUMNS
from analysis.campaign_io import RECORD_NAME as RECORD_NAME
from analysis.campaign_io import campaign_entries as campaign_entries
from analysis.campaign_io import incumbent_curve as incumbent_curve
from analysis.campaign_io import read_campaign as read_campaign
from analysis.campaign_io import read_campaign_incumbents as read_campaign_incumbents
from analysis.campaign_io import read_sweep as read_sweep
from analysis.campaign_io import sweep_full_budget as sweep_full_budget
from analysis.schema import InputTableError, Source, validate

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
