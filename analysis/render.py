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


# a performance table's optional column: the cell's bold mark differs under the paper's grouping
DIFFERS = "bold_differs_by_paper_grouping"
DIFFERS_NOTE = (
    " +: bold the other way by the paper's grouping of the mixed model (runs labelled 1..5 "
    "shared across experiments)."
)


def legend(metric: str, differs: bool = False) -> str:
    """What a performance table's numbers and marks mean (printed under its title)."""
    return (
        f"Each cell: the median over the optimisation runs of each run's median of "
        f"{LEGENDS[metric]} over its evaluation trainings; in parentheses the same median of "
        "the per-training standard deviation (what the paper labels CV). Bold: the best "
        "optimisation experiment of the column and every one not significantly different "
        "from it (mixed-effects test, p >= 0.05); the baseline (base/base) never competes. "
        "-: not run." + (DIFFERS_NOTE if differs else "")
    )


def _differs(perf: pd.DataFrame) -> bool:
    return DIFFERS in perf.columns and bool(perf[DIFFERS].any())


def render_markdown(perf: pd.DataFrame, decimals: int = 0, metric: str = "o_goal") -> str:
    """The paper's layout: a row per experiment cell, a column per objective, bold as the paper."""
    lines = [f"_{legend(metric, _differs(perf))}_"]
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
                cells.append(_cell_text(hit, decimals, "**{}**", "+"))
            if any(c != "-" for c in cells):
                lines.append(f"| {hpo}/{rpo} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _cell_text(hit: pd.DataFrame, decimals: int, bold: str, differs: str) -> str:
    if hit.empty:
        return "-"
    row = hit.iloc[0]
    text = f"{row['median']:.{decimals}f} ({row['median_std']:.{decimals}f})"
    mark = differs if bool(row.get(DIFFERS, False)) else ""
    return (bold.format(text) if row["bold"] else text) + mark


def render_latex(perf: pd.DataFrame, decimals: int = 0, metric: str = "o_goal") -> str:
    """A LaTeX table ready to input (booktabs, multirow), with caption and label.

    Rows: environment and algorithm, then hpo/rpo; columns: the objectives.
    """
    blocks = []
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
                    "$^{+}$",
                )
                for o in OBJECTIVES
            ]
            if any(c != "-" for c in cells):
                rows.append(latex_text(f"{hpo}/{rpo}") + " & " + " & ".join(cells) + r" \\")
        name = latex_text(f"{display(str(env))} {display(str(algo))}")
        blocks.append(
            [
                rf"\multirow{{{len(rows)}}}{{*}}{{{name}}} & " + rows[0],
                *(" & " + r for r in rows[1:]),
            ]
        )
    lines = [
        "% needs \\usepackage{booktabs,multirow}",
        *latex_table(
            "ll" + "r" * len(OBJECTIVES),
            " & hpo/rpo & " + " & ".join(display(o) for o in OBJECTIVES) + r" \\",
            blocks,
            latex_text(legend(metric, _differs(perf))),
            f"tab:{metric}",
        ),
    ]
    return "\n".join(lines) + "\n"


def latex_table(
    spec: str, header: str, blocks: list[list[str]], caption: str, label: str, size: str = ""
) -> list[str]:
    """A booktabs table float: `blocks` of body rows, a rule between them; `size`: font size."""
    body = [
        row for i, block in enumerate(blocks) for row in (*([r"\midrule"] if i else []), *block)
    ]
    return [
        r"\begin{table}[t]",
        r"\centering",
        *([size] if size else []),
        r"\begin{tabular}{" + spec + "}",
        r"\toprule",
        header,
        r"\midrule",
        *body,
        r"\bottomrule",
        r"\end{tabular}",
        rf"\caption{{{caption}}}",
        rf"\label{{{label}}}",
        r"\end{table}",
    ]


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
    yes/no, numbers to six significant digits; the CSV beside it keeps the raw values. The
    LaTeX is a landscape `longtable` that breaks across pages, its cell and experiment
    columns joined (`Ant PPO single`, `dehb/rs`) and its numbers to four significant
    digits, a column with one value throughout said once above it, so that it fits a page.
    """
    if fmt == "md":
        cols = list(table.columns)
        rows = [_plain_row(r, cols) for r in table.itertuples(index=False)]
        return (
            "\n".join(
                ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
                + ["| " + " | ".join(r) + " |" for r in rows]
            )
            + "\n"
        )
    shown = _joined(table)
    constant = [c for c in shown.columns if len(shown) > 1 and shown[c].nunique() == 1]
    said = ", ".join(f"{c.replace('_', ' ')}: {shown[c].iloc[0]}" for c in constant)
    return _longtable(shown.drop(columns=constant), said)


def _plain_row(row: tuple[Any, ...], cols: list[str]) -> list[str]:
    return [_plain(v, c) for v, c in zip(row, cols, strict=True)]


# columns shown as one in LaTeX: (new name, parts, separator)
_JOINED = (
    ("cell", ("environment", "algorithm", "objective"), " "),
    ("hpo/rpo", ("hpo", "rpo"), "/"),
    ("best", ("best_hpo", "best_rpo"), "/"),
)


def _joined(table: pd.DataFrame) -> pd.DataFrame:
    """`table` with each group of `_JOINED` columns it holds whole shown as one column."""
    shown = pd.DataFrame(
        {c: [_plain(v, c, digits=4) for v in table[c]] for c in table.columns}, index=table.index
    )
    if "objective" in table.columns:  # `single` / `multi` inside a joined cell
        shown["objective"] = table["objective"].astype(str)
    for name, parts, separator in _JOINED:
        if all(part in shown.columns for part in parts):
            at = list(shown.columns).index(parts[0])
            joined = [separator.join(v) for v in zip(*(shown[p] for p in parts), strict=True)]
            shown = shown.drop(columns=list(parts))
            shown.insert(at, name, joined)
    return shown


# LaTeX headers shorter than their column names (the CSV keeps the names)
_SHORT_HEADERS = {
    "p_value": "p",
    "p_white": "p White",
    "p_shapiro": "p Shapiro",
    "n_outliers": "outliers",
    "n_evaluations": "n",
    "p_improvement": "P(impr.)",
    "p_improvement_low": "P low",
    "p_improvement_high": "P high",
}


def _longtable(shown: pd.DataFrame, said: str = "") -> str:
    """`shown` as a landscape longtable; `said`: what holds for every row, above it."""
    cols = list(shown.columns)
    names = [_SHORT_HEADERS.get(c, c.replace("_", " ")) for c in cols]
    header = " & ".join(latex_text(name) for name in names) + r" \\"
    body = [
        " & ".join(latex_text(str(c)) for c in r) + r" \\" for r in shown.itertuples(index=False)
    ]
    return (
        "\n".join(
            [
                "% needs \\usepackage{booktabs,longtable,pdflscape}",
                r"\begin{landscape}",
                r"{\small\setlength{\tabcolsep}{3pt}",
                r"\begin{longtable}{" + "l" * len(cols) + "}",
                *([rf"\caption*{{{latex_text(said)}}} \\"] if said else []),
                r"\toprule",
                header,
                r"\midrule",
                r"\endhead",
                r"\bottomrule",
                r"\endfoot",
                *body,
                r"\end{longtable}}",
                r"\end{landscape}",
            ]
        )
        + "\n"
    )


_LABEL_COLUMNS = {"environment", "algorithm", "objective"}


def _plain(value: Any, column: str = "", digits: int = 6) -> str:
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if column in _LABEL_COLUMNS and isinstance(value, str):
        return display(value)
    if isinstance(value, float):
        if not np.isfinite(value):
            return ""
        return f"{value:.{digits}g}" if 1e-3 <= abs(value) < 1e6 else f"{value:.3g}"
    return str(value)
