"""The tidy evaluation table: one row per evaluation training, with a declared, validated schema.

Columns: the project's results schema, plus `direction` (which way o_goal improves, so
analysis never guesses it from an environment name) and `code_version`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

EXPERIMENT_ORDER: tuple[tuple[str, str], ...] = (
    ("base", "base"),
    ("base", "dehb"),
    ("dehb", "base"),
    ("dehb", "rs"),
    ("dehb", "dehb"),
)
"""(hpo, rpo) cells in the paper's row order; ties between cells are broken by this order."""

HPO_VALUES = ("base", "dehb")
RPO_VALUES = ("base", "dehb", "rs")
OBJECTIVES = ("single", "multi")
DIRECTIONS = ("minimize", "maximize")

STRING_COLUMNS = ("environment", "algorithm", "objective", "hpo", "rpo", "direction")
NUMERIC_COLUMNS = ("o_goal_mean", "o_goal_std", "default_return_mean", "default_return_std")
OPTIONAL_NUMERIC = ("optimisation_seed", "budget", "n_episodes", "env_steps", "wall_s")
REQUIRED_COLUMNS = (*STRING_COLUMNS, "optimisation_seed", "evaluation_seed", *NUMERIC_COLUMNS)
ALL_COLUMNS = (
    *REQUIRED_COLUMNS,
    "budget",
    "n_episodes",
    "env_steps",
    "wall_s",
    "config_json",
    "code_version",
    "policy",  # the evaluation training's saved policy (hpo_rs.load_policy), where kept
)
CELL_KEYS = ["environment", "algorithm", "objective", "hpo", "rpo"]
DISPLAY_NAMES = {
    "lunar": "LunarLander",  # the published data's label
    "lunarlander": "LunarLander",
    "ant": "Ant",
    "humanoid": "Humanoid",
    "wipe": "Wipe",
    "ppo": "PPO",
    "sac": "SAC",
    "single": "single objective",
    "multi": "multi objective",
}
"""What tables and figures print for the tidy labels (a label not listed prints as itself)."""


def environment_rank(name: str) -> int:
    """An environment's place in the paper's order (LunarLander, Ant, Humanoid, Wipe).

    Any other environment (env=gymnasium, env=brax, a user's own) ranks after them; callers
    break that tie by name, so their order is stable.
    """
    order = {label: rank for rank, label in enumerate(DISPLAY_NAMES)}
    return order.get(name, len(order))


def display(label: str) -> str:
    """The name a person reads for a tidy label."""
    return DISPLAY_NAMES.get(label, label)


SCALINGS = ("explicit", "implicit")
"""The optional `scaling` column (Brax SAC's reward scaling, Table 4); empty elsewhere."""


class InputTableError(ValueError):
    """An input table is malformed; the message names the file, the row and the column."""


@dataclass(frozen=True)
class Source:
    """Where a table came from, for error messages (`row` numbers are 1-based data rows)."""

    path: str
    row_offset: int = 2  # header line + 1-based numbering: data row i is file line i + 2


def _fail(source: Source, row: int | None, column: str, problem: str) -> InputTableError:
    where = f"{source.path}" + (f", line {row + source.row_offset}" if row is not None else "")
    return InputTableError(f"{where}, column `{column}`: {problem}")


def _check_allowed(df: pd.DataFrame, column: str, allowed: Iterable[str], source: Source) -> None:
    allowed = tuple(allowed)
    bad = ~df[column].isin(allowed)
    if bad.any():
        row = int(bad.to_numpy().nonzero()[0][0])
        raise _fail(
            source,
            row,
            column,
            f"unknown value {df[column].iloc[row]!r}; allowed: {', '.join(allowed)}",
        )


def _coerce_numeric(out: pd.DataFrame, source: Source, as_published: bool) -> None:
    """Make numeric columns numeric in place; required ones may not be empty."""
    for column in (*NUMERIC_COLUMNS, "evaluation_seed", *OPTIONAL_NUMERIC):
        if column not in out.columns:
            out[column] = pd.NA  # pragma: no mutate (None is as missing, also of dtype object)
            continue
        numeric = pd.to_numeric(out[column], errors="coerce")
        bad = numeric.isna() & out[column].notna()
        if column in (*NUMERIC_COLUMNS, "evaluation_seed"):
            bad |= out[column].isna()
        if bad.any():
            row = int(bad.to_numpy().nonzero()[0][0])
            raise _fail(source, row, column, f"not a number: {out[column].iloc[row]!r}")
        as_float = numeric.astype(float)  # pragma: no mutate (astype(None) is float64 too)
        infinite = numeric.notna() & ~np.isfinite(as_float)
        if infinite.any():
            row = int(infinite.to_numpy().nonzero()[0][0])
            raise _fail(source, row, column, f"not a finite number: {out[column].iloc[row]}")
        if column.endswith("_std") and not as_published:
            negative = numeric.notna() & (as_float < 0)
            if negative.any():
                row = int(negative.to_numpy().nonzero()[0][0])
                raise _fail(
                    source, row, column, f"a negative standard deviation: {out[column].iloc[row]}"
                )
        if column in ("evaluation_seed", "optimisation_seed"):
            fractional = numeric.notna() & (as_float % 1 != 0)
            if fractional.any():
                row = int(fractional.to_numpy().nonzero()[0][0])
                raise _fail(source, row, column, f"not an integer: {out[column].iloc[row]}")
        out[column] = numeric


def validate(df: pd.DataFrame, source: Source, as_published: bool = False) -> pd.DataFrame:
    """Check the tidy evaluation table and return it with canonical dtypes.

    A table of ours may not repeat an evaluation training nor hold a negative std;
    `as_published` keeps the study's published data as given, where both occur (listed
    among the report's data quirks).

    Raises:
        InputTableError: on a missing column, an unknown label, a non-numeric value, a
            baseline row with an optimisation seed (or an optimised row without one), a
            direction that differs within an environment, an empty table; in a table of
            ours also a repeated evaluation training or a negative std.
    """
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise _fail(
            source,
            None,
            missing[0],
            f"missing column(s) {missing}; required: {list(REQUIRED_COLUMNS)}",
        )
    if df.empty:
        raise _fail(source, None, "environment", "the table has no rows")
    out = df.copy()
    for column in STRING_COLUMNS:
        if out[column].isna().any():
            row = int(out[column].isna().to_numpy().nonzero()[0][0])
            raise _fail(source, row, column, "empty value")
        out[column] = out[column].astype(str)
    _check_allowed(out, "hpo", HPO_VALUES, source)
    _check_allowed(out, "rpo", RPO_VALUES, source)
    _check_allowed(out, "objective", OBJECTIVES, source)
    _check_allowed(out, "direction", DIRECTIONS, source)
    pairs = zip(out["hpo"], out["rpo"], strict=True)  # pragma: no mutate (one frame's columns)
    cells = set(pairs) - set(EXPERIMENT_ORDER)
    if cells:
        bad_cell = sorted(cells)[0]
        row = int(
            ((out["hpo"] == bad_cell[0]) & (out["rpo"] == bad_cell[1])).to_numpy().nonzero()[0][0]
        )
        raise _fail(
            source,
            row,
            "rpo",
            f"unknown experiment {bad_cell[0]}/{bad_cell[1]}; allowed: "
            + ", ".join(f"{h}/{r}" for h, r in EXPERIMENT_ORDER),
        )
    _coerce_numeric(out, source, as_published)
    out["optimisation_seed"] = out["optimisation_seed"].astype("Int64")
    out["evaluation_seed"] = out["evaluation_seed"].astype("Int64")
    is_base = (out["hpo"] == "base") & (out["rpo"] == "base")
    wrong = is_base == out["optimisation_seed"].notna()
    if wrong.any():
        row = int(wrong.to_numpy().nonzero()[0][0])
        raise _fail(
            source,
            row,
            "optimisation_seed",
            "baseline (base/base) rows have no optimisation seed; every other row has one",
        )
    directions = out.groupby("environment")["direction"].nunique()
    if (directions > 1).any():
        env = directions[directions > 1].index[0]
        raise _fail(source, None, "direction", f"environment {env!r} has more than one direction")
    for column in ("config_json", "code_version", "policy"):
        if column not in out.columns:
            out[column] = ""
    columns = list(ALL_COLUMNS)
    if "scaling" in out.columns:  # declared optional: kept, its labels checked
        given = out["scaling"].notna() & (out["scaling"].astype(str) != "")
        _check_allowed(  # on the whole table (its line numbers); an empty cell as a valid label
            out.assign(scaling=out["scaling"].where(given, SCALINGS[0])),  # pragma: no mutate
            "scaling",
            SCALINGS,
            source,
        )
        out["scaling"] = out["scaling"].mask(~given)  # an empty cell: no scaling given
        columns.append("scaling")
    if not as_published:
        _check_unique(
            out,
            [*CELL_KEYS, "optimisation_seed", "evaluation_seed", *columns[len(ALL_COLUMNS) :]],
            source,
        )
    return out[columns].reset_index(drop=True)


def _check_unique(df: pd.DataFrame, keys: list[str], source: Source) -> None:
    """One row per evaluation training: a repeated key would be counted twice."""
    repeated = df.duplicated(keys, keep=False)
    if repeated.any():
        rows = repeated.to_numpy().nonzero()[0]
        first = df.iloc[rows[0]][keys]
        same = [int(r) for r in rows if df.iloc[r][keys].equals(first)]
        lines = ", ".join(str(r + source.row_offset) for r in same)
        raise _fail(
            source,
            None,
            "evaluation_seed",
            f"lines {lines} are the same evaluation training ("
            + ", ".join(f"{k}={first[k]}" for k in keys)
            + "): one row per (cell, optimisation seed, evaluation seed); drop the duplicates",
        )
