"""The configurations the study found, as a reader reads them.

A run's searched values in protocol.md's names and units (`display_configuration`, from
either config dialect: the published `model_kwargs` or ours), the best optimisation run per
environment and algorithm (`best_configurations`, a tidy table), and that table in the
paper's layout (`render_best_configurations`: one table per algorithm, the parameters as
rows, the environments as columns; the configuration's JSON stays in the CSV).
"""

from __future__ import annotations

import json
from typing import Any

import pandas as pd

from analysis.render import latex_table, latex_text
from analysis.schema import CELL_KEYS, display
from analysis.tables import environment_order


def _flatten(config: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(config, dict):
        out: dict[str, Any] = {}
        for key, value in config.items():
            out.update(_flatten(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: config}


# display name -> the keys that hold it: the published `model_kwargs` (SB3 / Brax names), ours
HYPERPARAMETERS = {
    "learning rate": ("learning_rate",),
    "gamma": ("gamma", "discounting"),  # ours: algo.one_minus_gamma
    "GAE lambda": ("gae_lambda",),
    "clip range": ("clip_range", "clipping_epsilon"),
    "entropy coef": ("ent_coef", "entropy_cost"),
    "value coef": ("vf_coef", "vf_cost"),
    "batch size": ("batch_size",),
    "tau": ("tau",),
}
# the published reward keys -> protocol.md's names (ours already use them)
REWARD_NAMES = {
    "distance_rew_weight": "distance",
    "velocity_rew_weight": "velocity",
    "angle_rew_weight": "tilt",
    "leg_rew_weight": "legs",
    "forward_reward_weight": "forward",
    "healthy_reward": "healthy",
    "ctrl_cost_weight": "ctrl",
    "reward_scaling": "alpha",
}


def display_configuration(config: dict[str, Any]) -> dict[str, float]:
    """A run's searched values in protocol.md's names and units, from either config dialect.

    The discount is gamma itself (the published data store 1 - gamma in some rows: a value
    below 0.5 cannot be a discount the study used), reward weights as multipliers, alpha the
    Brax SAC reward scale.
    """
    published = "model_kwargs" in config
    hyper = config.get("model_kwargs", {}) if published else config.get("algo", {})
    out: dict[str, float] = {}
    for name, keys in HYPERPARAMETERS.items():
        value = next((hyper[k] for k in keys if k in hyper), None)
        if name == "gamma" and not published and "one_minus_gamma" in hyper:
            value = 1.0 - float(hyper["one_minus_gamma"])
        elif name == "gamma" and value is not None and float(value) < 0.5:
            value = 1.0 - float(value)
        if value is not None:
            out[name] = float(value)
    if published:
        weights = {REWARD_NAMES.get(k, k): v for k, v in config.get("reward_shape", {}).items()}
    else:
        reward = config.get("env", {}).get("reward", {})
        weights = dict(reward.get("weights", {}))
        if reward.get("scale", 1.0) != 1.0 or "scale_range" in reward:
            weights["alpha"] = reward.get("scale", 1.0)
    out.update({name: float(value) for name, value in weights.items()})
    return out


def _shown(values: dict[str, float]) -> str:
    return ", ".join(f"{name} {value:.5g}" for name, value in values.items())


def best_configurations(df: pd.DataFrame) -> pd.DataFrame:
    """The best evaluated configuration per (environment, algorithm).

    That is the optimisation run with the best median o_goal over its trainings, with its
    o_goal and default-shaped return (median, median std, CV), its configuration in display
    units (`display_configuration`) and as given (`configuration`, flattened, seeds dropped).
    """
    optimised = df[df["optimisation_seed"].notna()]
    out = []
    for _, group in optimised.groupby(["environment", "algorithm"], sort=True):
        per_run = (
            group.groupby([*CELL_KEYS, "optimisation_seed"])
            .agg(
                median=("o_goal_mean", "median"),
                median_std=("o_goal_std", "median"),
                return_median=("default_return_mean", "median"),
                return_median_std=("default_return_std", "median"),
                config_json=("config_json", "first"),
                n_evaluations=("o_goal_mean", "size"),
            )
            .reset_index()
        )
        maximize = group["direction"].iloc[0] == "maximize"
        row = per_run.sort_values("median", ascending=not maximize, kind="stable").iloc[0]
        config = json.loads(row["config_json"]) if row["config_json"] else {}
        flat = {k: v for k, v in _flatten(config).items() if "seed" not in k.split(".")[-1]}
        out.append(
            {
                **{k: row[k] for k in CELL_KEYS},
                "optimisation_seed": int(row["optimisation_seed"]),
                "n_evaluations": int(row["n_evaluations"]),
                "median": float(row["median"]),
                "median_std": float(row["median_std"]),
                "median_cv_percent": 100.0 * float(row["median_std"]) / abs(float(row["median"])),
                "return_median": float(row["return_median"]),
                "return_median_std": float(row["return_median_std"]),
                "return_cv_percent": 100.0
                * float(row["return_median_std"])
                / abs(float(row["return_median"])),
                "display_configuration": _shown(display_configuration(config)),
                "configuration": json.dumps(flat, sort_keys=True),
            }
        )
    return pd.DataFrame(out)


def _unflatten(flat: dict[str, Any]) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        node = nested
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return nested


def configuration_sheets(best: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Per algorithm, the best configurations: parameters as rows, environments as columns.

    First the objective, the experiment and its o_goal (median, median std), then each
    searched value ("" where an environment has no such parameter).
    """
    sheets: dict[str, pd.DataFrame] = {}
    ordered = best.sort_values(["algorithm", "environment"], key=environment_order, kind="stable")
    for algo, rows in ordered.groupby("algorithm", sort=False):
        columns: dict[str, dict[str, str]] = {}
        for _, row in rows.iterrows():
            values = display_configuration(_unflatten(json.loads(row["configuration"] or "{}")))
            columns[display(str(row["environment"]))] = {
                "objective": str(row["objective"]),  # single | multi
                "hpo/rpo": f"{row['hpo']}/{row['rpo']}",
                "o_goal": f"{row['median']:.4g} ({row['median_std']:.3g})",
                **{name: f"{value:.4g}" for name, value in values.items()},
            }
        sheets[display(str(algo))] = pd.DataFrame(columns).fillna("")
    return sheets


def render_best_configurations(best: pd.DataFrame, fmt: str) -> str:
    """The best configurations in the paper's layout, as Markdown (`md`) or LaTeX (`tex`)."""
    parts = []
    for algo, sheet in configuration_sheets(best).items():
        envs = list(sheet.columns)
        if fmt == "md":
            lines = [
                f"**{algo}**",
                "",
                "| | " + " | ".join(envs) + " |",
                "|---" * (len(envs) + 1) + "|",
            ]
            lines += [f"| {name} | " + " | ".join(row) + " |" for name, row in sheet.iterrows()]
            parts.append("\n".join(lines) + "\n")
            continue
        body = [
            latex_text(str(name)) + " & " + " & ".join(latex_text(v) for v in row) + r" \\"
            for name, row in sheet.iterrows()
        ]
        caption = (
            f"The best configuration of {latex_text(algo)} per environment: the optimisation "
            "run with the best median o\\_goal; its objective, experiment (hpo/rpo), median "
            "(median std) and searched values."
        )
        table = latex_table(
            "l" + "r" * len(envs),
            " & " + " & ".join(latex_text(e) for e in envs) + r" \\",
            [body[:3], body[3:]],
            caption,
            f"tab:best_{algo.lower()}",
            size=r"\small\setlength{\tabcolsep}{4pt}",
        )
        parts.append("\n".join(table) + "\n")
    if fmt == "md":
        return "\n".join(parts)
    return "% needs \\usepackage{booktabs}\n" + "\n".join(parts)
