"""The report a person reads: `report.md` and a self-contained `report.html`.

Both carry provenance (input, published data or own campaign, rows, code revisions, date),
a caption under every table and figure, the LME table and the data quirks the analysis found.
The tables and figures commands leave `provenance.json` and `quirks.json` beside their output
for it; the HTML embeds each figure as a data URI and each table as HTML, so one file travels.
"""

from __future__ import annotations

import base64
import html
import json
import os
import subprocess
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import markdown
import numpy as np
import pandas as pd

from analysis.schema import CELL_KEYS

PROVENANCE = "provenance.json"
QUIRKS = "quirks.json"
TABLES = (
    ("task_performance", "Task performance", "The paper's Table 2."),
    ("default_shaped", "Default-shaped return", "The same cells scored by the default reward."),
    ("lme", "Mixed-effects tests", "Each cell against its column's best optimisation experiment: "
     "p-value of the experiment effect (REML, random intercept per optimisation run), White's "
     "and Shapiro-Wilk's p-values on the residuals, points beyond 2 sd removed."),
    ("scaling", "Explicit vs implicit reward scaling", "The paper's Table 4 (Brax SAC)."),
    ("best_configurations", "Best configurations", "The paper's best-configuration tables: "
     "per algorithm, for each environment the optimisation run with the best median o_goal, "
     "its objective, experiment, median (median std) and searched values in protocol.md's "
     "names and units (the full configuration: best_configurations.csv)."),
    ("iqm_probability_of_improvement", "IQM and probability of improvement",
     "Beyond the paper: interquartile mean with a stratified-bootstrap 95% interval and the "
     "probability that dehb/dehb beats the cell."),
)  # fmt: skip


def revision() -> str:
    """This code's git commit, or `unknown` outside a clone."""
    root = Path(__file__).resolve().parent.parent
    done = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True
    )
    return done.stdout.strip() if done.returncode == 0 else "unknown"


GROUPING_WORDS = {
    "run": "one random intercept per optimisation run (each cell's runs its own); "
    "`--grouping paper` shares the labels 1-5 across cells, as the paper did",
    "paper": "the paper's: run labels 1-5 shared across the compared cells",
}


def provenance(
    evaluations: Path, df: pd.DataFrame, published: bool, grouping: str = "run"
) -> dict[str, Any]:
    """What a table was made from, for the report's first lines (plain words and numbers)."""
    versions = sorted({str(v) for v in df.get("code_version", pd.Series(dtype=str)) if str(v)})
    try:  # as the user named it: relative to where the command ran, when it is under it
        shown = str(evaluations.resolve().relative_to(Path.cwd()))
    except ValueError:
        shown = str(evaluations)
    return {
        "input": shown,
        "source": "the study's published data (ADA-research/combined_hpo_and_reward_shaping "
        "@0012b92)"
        if published
        else "an hpo-rs campaign",
        "rows": len(df),
        "code_versions_of_the_trainings": ", ".join(versions) or "none recorded",
        "analysis_revision": revision(),
        "mixed-effects grouping": GROUPING_WORDS.get(grouping, grouping),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def table_quirks(df: pd.DataFrame) -> list[str]:
    """What is odd in an evaluation table and was kept as given."""
    quirks = []
    keys = [*CELL_KEYS, "optimisation_seed", "evaluation_seed"]
    duplicated = df[df.duplicated(keys, keep=False)]
    runs = duplicated.drop_duplicates([*CELL_KEYS, "optimisation_seed"])
    if len(runs):
        quirks.append(f"{len(runs)} optimisation run(s) have an evaluation seed more than once")
    negative = int((df["default_return_std"] < 0).sum())
    if negative:
        quirks.append(f"{negative} row(s) have a negative default-shaped return std")
    quirks += _impossible_spreads(df)
    return quirks


def _impossible_spreads(df: pd.DataFrame) -> list[str]:
    """Rows whose o_goal std no episodes of theirs can have.

    n values >= 0 with mean m have a std of at most m * sqrt(n - 1) (all of it in one
    episode): where an environment's o_goal is never negative, a larger std is a recording
    error (the published SAC Wipe row with mean 1.16 and std 426, whose panel's axis it
    stretched to 37,000).
    """
    found = []
    if "n_episodes" not in df.columns:
        return []
    episodes = pd.to_numeric(df["n_episodes"], errors="coerce")
    for env, rows in df.groupby("environment"):
        if (rows["o_goal_mean"] < 0).any():
            continue
        n = episodes.loc[rows.index]
        bound = rows["o_goal_mean"] * np.sqrt((n - 1).clip(lower=0))
        for _, r in rows[rows["o_goal_std"] > bound].iterrows():
            run = "baseline" if pd.isna(r["optimisation_seed"]) else f"run {r['optimisation_seed']}"
            found.append(
                f"{env} {r['algorithm']} {r['objective']} {r['hpo']}/{r['rpo']} {run} evaluation "
                f"seed {r['evaluation_seed']}: o_goal mean {r['o_goal_mean']:.4g} with std "
                f"{r['o_goal_std']:.4g}, more than any {int(n[r.name])} non-negative episodes can "
                "have (kept as given)"
            )
    return found


def landscape_quirks(copies: Mapping[str, str]) -> list[str]:
    """Landscape tables that are byte copies of another (marked in the figures, not drawn).

    `copies` as `analysis.io.landscape_copies` gives it: copy -> original.
    """
    return [
        f"landscape {copy} is a byte copy of {original}: its panel is marked, not drawn"
        for copy, original in copies.items()
    ]


def incumbent_quirks(incumbents: pd.DataFrame) -> list[str]:
    """Incumbent trajectories stored with the opposite sign (negated when read)."""
    if "sign_corrected" not in incumbents.columns:
        return []
    keys = [*CELL_KEYS, "optimisation_seed"]
    flipped = incumbents[incumbents["sign_corrected"]].drop_duplicates(keys)
    return [
        f"incumbent trajectory of {r.environment} {r.algorithm} {r.objective} {r.hpo}/{r.rpo} "
        f"run {r.optimisation_seed} was stored with the opposite sign; negated"
        for r in flipped.itertuples()
    ]


def _load(folder: Path, name: str) -> Any:
    path = folder / name
    return json.loads(path.read_text()) if path.is_file() else None


FIGURES = (  # stem pattern (algo, landscape name filled in), caption; the report's order
    ("{algo}_boxplots_aggregated", "{ALGO}: the task objective of every evaluation training "
     "and its std over episodes, per experiment; single and multi objective side by side; the "
     "baseline's median in red (the paper's Figures 2 and 3)"),
    ("{algo}_boxplots_separated", "{ALGO}: the same, one point per optimisation run (its "
     "median) (the paper's Figures 9 and 10)"),
    ("{algo}_incumbent_performance", "{ALGO}: the incumbent's value over the optimisation "
     "steps, median over the runs with their min/max band, per experiment; the baseline dashed"),
    ("landscape_{name}", "Landscape {name}: the mean task objective over a grid of one "
     "hyperparameter and one reward weight, with the optimal weight per hyperparameter value "
     "(or the reverse) and the optimisations' incumbents"),
    ("sweep", "One sweep: the incumbent over env steps, every trial's value by rung, the seeds' "
     "spread"),
)  # fmt: skip


def _figure_match(stem: str) -> tuple[int, str]:
    """(its place in FIGURES, its caption) for a figure's file stem."""
    for place, (pattern, caption) in enumerate(FIGURES):
        prefix, _, suffix = pattern.partition("{")
        tail = suffix.partition("}")[2]
        if stem.startswith(prefix) and stem.endswith(tail) and len(stem) > len(prefix + tail):
            middle = stem[len(prefix) : len(stem) - len(tail)]
            return place, caption.format(algo=middle, ALGO=middle.upper(), name=middle)
        if pattern == stem:
            return place, caption
    return len(FIGURES), stem.replace("_", " ")


def figure_caption(stem: str) -> str:
    """What a figure shows, from its file name (a name we do not know: the name itself)."""
    return _figure_match(stem)[1]


def _figure_order(png: Path) -> tuple[int, str]:
    return _figure_match(png.stem)[0], png.stem


def write_report(tables: Path, figures: Path, out: Path) -> list[Path]:
    """`out` (Markdown) and its `.html` twin from the tables and figures folders."""
    origin = _load(tables, PROVENANCE) or {}
    quirks = [*(_load(tables, QUIRKS) or []), *(_load(figures, QUIRKS) or [])]
    title = "hpo-rs report: " + origin.get("source", "unknown input")
    facts = [f"{k.replace('_', ' ')}: {v}" for k, v in origin.items()]
    md = [f"# {title}\n", *(f"- {f}" for f in facts), ""]
    body = [f"<h1>{html.escape(title)}</h1>", "<ul>"]
    body += [f"<li>{html.escape(str(f))}</li>" for f in facts] + ["</ul>"]
    if quirks:
        md += ["## Data quirks (kept as given)\n", *(f"- {q}" for q in quirks), ""]
        body += ["<h2>Data quirks (kept as given)</h2><ul>"]
        body += [f"<li>{html.escape(q)}</li>" for q in quirks] + ["</ul>"]
    present = [t for t in TABLES if (tables / f"{t[0]}.csv").is_file()]
    for number, (name, heading, caption) in enumerate(present, start=1):
        text = (tables / f"{name}.md").read_text()
        md += [f"## Table {number}: {heading}\n", text, f"*{caption}*\n"]
        body += [
            f"<h2>Table {number}: {html.escape(heading)}</h2>",
            # the formatted table the Markdown holds (bold marks, display names), not a dump
            markdown.markdown(text, extensions=["tables"]),
            f"<p class='caption'>{html.escape(caption)}</p>",
        ]
    for number, png in enumerate(sorted(figures.glob("*.png"), key=_figure_order), start=1):
        caption = f"Figure {number}: {figure_caption(png.stem)}"
        md += [f"![{png.stem}]({os.path.relpath(png, out.parent)})\n", f"*{caption}*\n"]
        data = base64.b64encode(png.read_bytes()).decode()
        body += [
            f"<figure><img alt='{html.escape(png.stem)}' src='data:image/png;base64,{data}'>",
            f"<figcaption>{html.escape(caption)}</figcaption></figure>",
        ]
    style = (
        "body{font-family:sans-serif;max-width:70em;margin:auto}img{max-width:100%}"
        "table{border-collapse:collapse;font-size:small}td,th{border:1px solid #ccc;"
        "padding:2px 6px}.caption,figcaption{font-style:italic;color:#444}"
    )
    page = (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    twin = out.with_suffix(".html")
    out.write_text("\n".join(md) + "\n")
    twin.write_text(page)
    return [out, twin]
