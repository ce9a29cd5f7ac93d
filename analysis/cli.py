"""The `python -m analysis tables|figures|report|collect` commands.

They are what `make tables`, `make figures` and `make report` run; `collect` is what the
campaign driver runs to rebuild a campaign folder's `evaluations.csv` and `incumbents.csv`.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import logging
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pandas as pd

from analysis import published, report
from analysis.configurations import best_configurations, render_best_configurations
from analysis.figures import (
    BASELINE_CONVENTIONS,
    boxplot_figures,
    incumbent_figures,
    landscape_figures,
    sweep_figures,
)
from analysis.files import write_atomic
from analysis.intervals import iqm_table, render_iqm
from analysis.io import (
    CAMPAIGN_ENTRY,
    PUBLISHED_INCUMBENTS,
    PUBLISHED_LANDSCAPES,
    published_root,
    read_campaign,
    read_campaign_incumbents,
    read_evaluations,
    read_incumbent_table,
    read_incumbents,
    read_landscape,
    read_sweep,
    sweep_full_budget,
)
from analysis.landscapes import landscape_configurations, landscape_copies
from analysis.render import DIFFERS, render_latex, render_markdown, render_plain
from analysis.schema import CELL_KEYS, InputTableError
from analysis.stats import GROUPINGS
from analysis.tables import column_tests, main_results, scaling_table

log = logging.getLogger("analysis")


def _write(path: Path, text: str) -> None:
    """Write atomically: a reader sees the old file or the whole new one."""
    write_atomic(path, text)


@contextlib.contextmanager
def _exclusive(path: Path) -> Iterator[None]:
    """Hold an exclusive flock on `path` (waiting for it): one collector at a time."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield


def collect(folder: Path, out: Path) -> list[Path]:
    """A campaign folder's tidy tables from every record under it, written atomically.

    Several campaign drivers may share a folder: each collects when it ends, one at a time
    (a lock), and each reads every record there, so the last one writes the whole table.
    """
    with _exclusive(folder / ".collect.lock"):
        evaluations = read_campaign(folder, allow_empty=True)
        incumbents = read_campaign_incumbents(folder)
        paths = [out / "evaluations.csv", out / "incumbents.csv"]
        _write(paths[0], evaluations.to_csv(index=False))
        _write(paths[1], incumbents.to_csv(index=False))
    log.info("%d evaluation trainings, %d incumbent steps", len(evaluations), len(incumbents))
    return paths


def _write_table(
    table: pd.DataFrame, out: Path, name: str, markdown: str | None = None, latex: str | None = None
) -> list[Path]:
    paths = [out / f"{name}.csv", out / f"{name}.md", out / f"{name}.tex"]
    _write(paths[0], table.to_csv(index=False))
    _write(paths[1], markdown if markdown is not None else render_plain(table, "md"))
    _write(paths[2], latex if latex is not None else render_plain(table, "tex"))
    return paths


def write_tables(
    evaluations: Path,
    out: Path,
    grouping: str,
    decimals: int,
    reps: int,
    seed: int,
    baselines_compete: bool = False,
) -> list[Path]:
    """Every table of the paper (and the interval table beyond it) into `out`."""
    everything = read_evaluations(evaluations)
    log.info("read %d evaluation trainings from %s", len(everything), evaluations)
    out.mkdir(parents=True, exist_ok=True)
    origin = report.provenance(
        evaluations, everything, published_root(evaluations) is not None, grouping
    )
    _write(out / report.PROVENANCE, json.dumps(origin, indent=2))
    _write(out / report.QUIRKS, json.dumps(report.table_quirks(everything), indent=2))
    df = main_results(everything)  # implicit-scaling runs only in Table 4
    paths: list[Path] = []
    lme_parts = []
    for metric, name in (("o_goal", "task_performance"), ("default_return", "default_shaped")):
        perf, lme = column_tests(df, metric, grouping, decimals, baselines_compete)
        lme_parts.append(lme)
        marked = perf
        if grouping != "paper":  # where the paper's grouping marks a cell the other way
            theirs, _ = column_tests(df, metric, "paper", decimals, baselines_compete)
            paper = perf[CELL_KEYS].merge(theirs[[*CELL_KEYS, "bold"]], on=CELL_KEYS, how="left")
            marked = perf.assign(**{DIFFERS: perf["bold"].to_numpy() != paper["bold"].to_numpy()})
        paths += _write_table(
            perf,
            out,
            name,
            render_markdown(marked, decimals, metric),
            render_latex(marked, decimals, metric),
        )
    paths += _write_table(pd.concat(lme_parts, ignore_index=True), out, "lme")
    best = best_configurations(df)
    paths += _write_table(
        best,
        out,
        "best_configurations",
        render_best_configurations(best, "md"),
        render_best_configurations(best, "tex"),
    )
    scaling = scaling_table(everything, grouping)
    if scaling is None:
        log.info("no cell ran both reward scalings: no explicit vs implicit scaling table")
    else:
        paths += _write_table(scaling, out, "scaling")
    iqm = iqm_table(df, reps=reps, seed=seed)
    paths += _write_table(
        iqm, out, "iqm_probability_of_improvement", render_iqm(iqm, "md"), render_iqm(iqm, "tex")
    )
    return paths


def write_figures(
    evaluations: Path,
    out: Path,
    landscape_cell: tuple[str, str] = ("lunarlander", "ppo"),
    baseline_convention: str = "stated",
) -> list[Path]:
    """Boxplots from the evaluations; incumbent curves and landscapes where the data have them.

    `landscape_cell`: the (environment, algorithm) whose runs the landscape figures mark
    (`--landscape-cell`; the study's landscapes are LunarLander PPO's);
    `baseline_convention`: how the multi-objective baseline line is computed
    (`figures.BASELINE_CONVENTIONS`).
    """
    out.mkdir(parents=True, exist_ok=True)
    df = read_evaluations(evaluations)
    paths = boxplot_figures(df, out)
    root = published_root(evaluations)
    # a campaign's folder holds incumbents.csv and landscapes/ beside evaluations.csv
    folder = evaluations if evaluations.is_dir() else evaluations.parent
    if root:
        published = root / PUBLISHED_INCUMBENTS
        incumbents = read_incumbents(published) if published.is_file() else None
    else:
        ours = folder / "incumbents.csv"
        if next(folder.rglob(CAMPAIGN_ENTRY), None) is not None:
            incumbents = read_campaign_incumbents(folder)
        else:
            incumbents = read_incumbent_table(ours) if ours.is_file() else None
    quirks = []
    if incumbents is not None and len(incumbents):
        paths += incumbent_figures(incumbents, out, df, baseline_convention)
        quirks += report.incumbent_quirks(incumbents)
    landscape_dir = (root / PUBLISHED_LANDSCAPES) if root else (folder / "landscapes")
    if landscape_dir.is_dir():
        tables = [p for p in sorted(landscape_dir.glob("*.csv")) if ".missing" not in p.suffixes]
        grids = {p.stem: read_landscape(p) for p in tables}
        copies = landscape_copies(tables)
        paths += landscape_figures(
            grids,
            out,
            copies=copies,
            incumbents=landscape_configurations(df, "dehb", "dehb", *landscape_cell, "single"),
            baseline=landscape_configurations(df, "base", "base", *landscape_cell).head(1),
        )
        quirks += report.landscape_quirks(copies)
    _write(out / report.QUIRKS, json.dumps(quirks, indent=2))
    return paths


def _export_optuna(args: argparse.Namespace) -> int:
    from analysis.optuna_export import ExportError, export, follow

    try:
        if args.follow:
            added = follow(args.dir, args.storage, args.study_name, args.poll_s)
        else:
            _, added = export(args.dir, args.storage, args.study_name)
    except ExportError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    log.info(
        "%d trial(s) of %s exported to %s; view them: optuna-dashboard %s",
        added,
        args.dir,
        args.storage,
        args.storage,
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run one command."""
    parser = argparse.ArgumentParser(prog="python -m analysis", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    fetch_parser = sub.add_parser("published", help="download the study's published data")
    fetch_parser.add_argument(
        "--url", default=None, help="https:// or file:// base (default: the pinned commit)"
    )
    fetch_parser.add_argument("--out", type=Path, required=True)
    sweep_parser = sub.add_parser("sweep", help="the figures of one sweep (while it runs, too)")
    sweep_parser.add_argument("dir", type=Path, help="a sweep folder (trials.jsonl)")
    sweep_parser.add_argument("--out", type=Path, default=None, help="default: DIR/figures")
    optuna_parser = sub.add_parser(
        "optuna", help="a sweep as an Optuna study (for optuna-dashboard)"
    )
    optuna_parser.add_argument("dir", type=Path, help="a sweep folder")
    optuna_parser.add_argument(
        "--storage", required=True, help="an Optuna storage URL, e.g. sqlite:///sweep.db"
    )
    optuna_parser.add_argument("--study-name", default=None, help="default: the folder's name")
    optuna_parser.add_argument(
        "--follow",
        action="store_true",
        help="keep exporting until the sweep ends (finished, stopped, aborted, or its driver "
        "killed), then say which",
    )
    optuna_parser.add_argument(
        "--poll-s", type=float, default=5.0, help="--follow: seconds between looks"
    )
    for name in ("tables", "figures", "report", "collect"):
        p = sub.add_parser(name)
        p.add_argument(
            "--input",
            type=Path,
            required=True,
            help="a campaign folder, an evaluation table (CSV) or a folder holding one "
            "(report: the tables folder)",
        )
        p.add_argument(
            "--out",
            type=Path,
            required=name != "collect",
            help="output folder (report: output file; collect: default the input folder)",
        )
        if name == "tables":
            p.add_argument(
                "--grouping",
                choices=GROUPINGS,
                default="run",
                help="random-intercept groups: one per optimisation run (default), "
                "or the paper's labels shared across experiments",
            )
            p.add_argument(
                "--decimals",
                type=int,
                default=0,
                help="rounding of medians when choosing the best cell",
            )
            p.add_argument(
                "--baselines-compete",
                action="store_true",
                help="let the baseline be the best cell and be tested (the paper: never)",
            )
            p.add_argument("--bootstrap-reps", type=int, default=1000)
            p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
        if name == "report":
            p.add_argument("--figures", type=Path, required=True)
        if name == "figures":
            p.add_argument(
                "--landscape-cell",
                nargs=2,
                metavar=("ENV", "ALGO"),
                default=("lunarlander", "ppo"),
                help="the environment and algorithm of the landscape grids (default: the "
                "study's, lunarlander ppo)",
            )
            p.add_argument(
                "--baseline-convention",
                choices=BASELINE_CONVENTIONS,
                default="stated",
                help="the multi-objective baseline line: the stated scalarisation "
                "w_mean*mean -/+ w_std*std (default), or the paper's w_mean*mean*(1 -/+ std/100)",
            )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.command == "published":
        try:
            paths = published.fetch(args.url or published.URL, args.out)
        except published.DownloadError as err:
            sys.stderr.write(f"error: {err}\n")
            return 2
        log.info(
            "%d published files verified in %s (commit %s)", len(paths), args.out, published.COMMIT
        )
        return 0
    if args.command == "optuna":
        return _export_optuna(args)
    if args.command in ("tables", "figures") and args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} is a file; give a folder")
    start = time.perf_counter()
    try:
        paths = _run(args)
    except (InputTableError, FileNotFoundError, IsADirectoryError, NotADirectoryError) as err:
        sys.stderr.write(f"error: {err}\n")  # one line: the file, line and column are in it
        return 2
    log.info("wrote %d files to %s in %.1f s", len(paths), args.out, time.perf_counter() - start)
    return 0


def _run(args: argparse.Namespace) -> list[Path]:
    if args.command == "tables":
        return write_tables(
            args.input,
            args.out,
            args.grouping,
            args.decimals,
            args.bootstrap_reps,
            args.seed,
            args.baselines_compete,
        )
    if args.command == "figures":
        return write_figures(
            args.input, args.out, tuple(args.landscape_cell), args.baseline_convention
        )
    if args.command == "sweep":
        args.out = args.out or args.dir / "figures"
        full_budget = sweep_full_budget(args.dir)
        return sweep_figures(
            read_sweep(args.dir), args.out, folder=str(args.dir), full_budget=full_budget
        )
    if args.command == "collect":
        args.out = args.out or args.input
        return collect(args.input, args.out)
    return report.write_report(args.input, args.figures, args.out)
