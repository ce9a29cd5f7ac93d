"""The tables as people read them: the paper's layout in Markdown and LaTeX, plain tables too.

`analysis.tables` computes each table as a tidy DataFrame; this module only formats: bold
marks as the table says, display names, numbers as printed, LaTeX's special characters escaped.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from analysis.schema import EXPERIMENT_ORDER, OBJECTIVES, display

LEGENDS = {
    "o_goal": "the task objective o_goal",
    "default_return": "the environment's default-shaped return",
}


def legend(metric: str) -> str:
    """What a performance table's numbers and marks mean (printed under its title)."""
    return (
        f"Each cell: the median over the optimisation runs of each run's median of "
        f"{LEGENDS[metric]} over its evaluation trainings; in parentheses the same median of "
        "the per-training standard deviation (what the paper labels CV). Bold: the best "
        "optimisation experiment of the column and every one not significantly different "
        "from it (mixed-effects test, p >= 0.05); the baseline (base/base) never competes. "
        "-: not run."
    )


def render_markdown(perf: pd.DataFrame, decimals: int = 0, metric: str = "o_goal") -> str:
    """The paper's layout: a row per experiment cell, a column per objective, bold as the paper."""
    lines = [f"_{legend(metric)}_"]
    for (env, algo), block in perf.groupby(["environment", "algorithm"], sort=False):
        lines += [
            f"\n**{display(str(env))} {display(str(algo))}**\n",
            "| hpo/rpo | " + " | ".join(display(o) for o in OBJECTIVES) + " |",
            "|---|" + "---|" * len(OBJECTIVES),
        ]
        for hpo, rpo in EXPERIMENT_ORDER:
            cells = []
            for objective in OBJECTIVES:
                hit = block[
                    (block["hpo"] == hpo)
                    & (block["rpo"] == rpo)
                    & (block["objective"] == objective)
                ]
                cells.append(_cell_text(hit, decimals, "**{}**"))
            if any(c != "-" for c in cells):
                lines.append(f"| {hpo}/{rpo} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _cell_text(hit: pd.DataFrame, decimals: int, bold: str) -> str:
    if hit.empty:
        return "-"
    row = hit.iloc[0]
    text = f"{row['median']:.{decimals}f} ({row['median_std']:.{decimals}f})"
    return bold.format(text) if row["bold"] else text


def render_latex(perf: pd.DataFrame, decimals: int = 0, metric: str = "o_goal") -> str:
    """A LaTeX table ready to input (booktabs, multirow), with caption and label.

    Rows: environment and algorithm, then hpo/rpo; columns: the objectives.
    """
    lines = [
        "% needs \\usepackage{booktabs,multirow}",
        r"\begin{table}[t]",
        r"\centering",
        r"\begin{tabular}{ll" + "r" * len(OBJECTIVES) + "}",
        r"\toprule",
        " & hpo/rpo & " + " & ".join(display(o) for o in OBJECTIVES) + r" \\",
        r"\midrule",
    ]
    for (env, algo), block in perf.groupby(["environment", "algorithm"], sort=False):
        rows = []
        for hpo, rpo in EXPERIMENT_ORDER:
            cells = [
                _cell_text(
                    block[
                        (block["hpo"] == hpo) & (block["rpo"] == rpo) & (block["objective"] == o)
                    ],
                    decimals,
                    r"\textbf{{{}}}",
                )
                for o in OBJECTIVES
            ]
            if any(c != "-" for c in cells):
                rows.append(latex_text(f"{hpo}/{rpo}") + " & " + " & ".join(cells) + r" \\")
        name = latex_text(f"{display(str(env))} {display(str(algo))}")
        lines += [
            rf"\multirow{{{len(rows)}}}{{*}}{{{name}}} & " + rows[0],
            *(" & " + row for row in rows[1:]),
            r"\midrule",
        ]
    lines[-1] = r"\bottomrule"
    lines += [
        r"\end{tabular}",
        rf"\caption{{{latex_text(legend(metric))}}}",
        rf"\label{{tab:{metric}}}",
        r"\end{table}",
    ]
    return "\n".join(lines) + "\n"


_LATEX_SPECIAL = {c: "\\" + c for c in "&%$#_{}"} | {
    "\\": r"\textbackslash{}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    ">": r"\textgreater{}",
    "<": r"\textless{}",
}


def latex_text(text: str) -> str:
    """Plain text set as LaTeX text: its special characters escaped.

    `o_goal`, `p >= 0.05` and `arm_limit_collision_penalty` compile and print as written.
    """
    text = text.replace(">=", "\x00geq").replace("<=", "\x00leq")
    escaped = "".join(_LATEX_SPECIAL.get(c, c) for c in text)
    return escaped.replace("\x00geq", r"$\geq$").replace("\x00leq", r"$\leq$")


def render_plain(table: pd.DataFrame, fmt: str) -> str:
    """Any tidy table as Markdown (`md`) or booktabs LaTeX (`tex`), for a reader.

    Labels in their display names (LunarLander, PPO, single objective), true/false as
    yes/no, numbers to six significant digits; the CSV beside it keeps the raw values.
    """
    cols = list(table.columns)
    rows = [
        [_plain(v, c) for v, c in zip(r, cols, strict=True)] for r in table.itertuples(index=False)
    ]
    if fmt == "md":
        return (
            "\n".join(
                ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
                + ["| " + " | ".join(r) + " |" for r in rows]
            )
            + "\n"
        )
    body = [" & ".join(latex_text(c) for c in r) + r" \\" for r in rows]
    header = " & ".join(latex_text(c) for c in cols) + r" \\"
    return (
        "\n".join(
            [
                r"\begin{tabular}{" + "l" * len(cols) + "}",
                r"\toprule",
                header,
                r"\midrule",
                *body,
                r"\bottomrule",
                r"\end{tabular}",
            ]
        )
        + "\n"
    )


_LABEL_COLUMNS = {"environment", "algorithm", "objective"}


def _plain(value: Any, column: str = "") -> str:
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if column in _LABEL_COLUMNS and isinstance(value, str):
        return display(value)
    if isinstance(value, float):
        if not np.isfinite(value):
            return ""
        return f"{value:.6g}" if 1e-3 <= abs(value) < 1e6 else f"{value:.3g}"
    return str(value)
