"""What a sweep writes for people and tools, derived from the journal (always rewritable).

One record per trial, the incumbent's history, the results file and the progress line.

`trials.jsonl` and `incumbent.jsonl` take one line per record (appended after each tell,
rewritten atomically from the state after a resume and at the end);
`optimization_results.yaml` and `final_config.yaml` are rewritten when the incumbent moves.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hydra_plugins.hpo_rs_sweeper._files import finite_or_none, naming_a_full_disk, write_atomic
from hydra_plugins.hpo_rs_sweeper._trials import Best
from omegaconf import OmegaConf

if TYPE_CHECKING:  # _state reads the records' types: no import cycle at run time
    from hydra_plugins.hpo_rs_sweeper._state import TrialState

log = logging.getLogger(__name__)

TRIALS = "trials.jsonl"  # one line per told trial: what people, warm starts and tools read


@dataclass(frozen=True)
class TrialRecord:
    """One told trial, as a line of `trials.jsonl`."""

    trial_id: int
    config: dict[str, Any]
    bracket: int
    rung: int
    budget: int
    origin: str
    seeds: list[int | list[int]]
    seed_values: list[float]
    value: float | None  # raw, in the task's units
    fitness: float  # what the optimizer minimised
    direction: str
    cost: int  # env steps: the budget times the trial's own seeds
    status: str  # ok | failed | infeasible
    errors: list[str]
    retries: int
    job_ids: list[str | None]
    job_nums: list[int | None]
    job_dirs: list[str | None]  # relative to the sweep dir when inside it
    asked_at: float
    told_at: float
    overrides: list[str]


@dataclass(frozen=True)
class IncumbentRecord:
    """A change of incumbent, as a line of `incumbent.jsonl`."""

    trial_id: int
    config: dict[str, Any]
    value: float
    fitness: float
    budget: int
    cumulative_cost: int
    wall_s: float
    n_trials: int


def _line(record: TrialRecord | IncumbentRecord) -> str:
    # an infinite fitness (a failure with no value to stand in) is null: strict JSON
    return json.dumps(finite_or_none(asdict(record)), allow_nan=False) + "\n"


def _append(path: Path, line: str) -> None:
    """One more line (a resume rewrites the whole file from the journal, torn or not)."""
    with naming_a_full_disk(path, "a line"), path.open("a") as handle:
        handle.write(line)


def _clock(seconds: float) -> str:
    """h:mm of a duration (rounded up to the minute: an ETA never says 0:00 too early)."""
    minutes = math.ceil(seconds / 60)
    return f"{minutes // 60}:{minutes % 60:02d}"


class Outputs:
    """The files of one sweep dir that are derived from its journal."""

    def __init__(
        self,
        sweep_dir: Path,
        algorithm: str,
        incumbent_rule: str,
        sign: float,
        write_final_config: Callable[[list[str]], None],
    ) -> None:
        self.sweep_dir = sweep_dir
        self.algorithm = algorithm
        self.incumbent_rule = incumbent_rule
        self.sign = sign
        self.write_final_config = write_final_config

    def append(
        self,
        record: TrialRecord,
        incumbent: IncumbentRecord | None,
        bests: dict[str, Best | None],
        trials: list[TrialRecord],
    ) -> None:
        """After a tell: one more line; the result files too when the incumbent moved."""
        _append(self.sweep_dir / TRIALS, _line(record))
        if incumbent is not None:
            _append(self.sweep_dir / "incumbent.jsonl", _line(incumbent))
            self.write_results(bests, trials)

    def rewrite(
        self,
        trials: list[TrialRecord],
        incumbents: list[IncumbentRecord],
        bests: dict[str, Best | None],
    ) -> None:
        """Every output from the state (fresh start, after a resume, at the end)."""
        write_atomic(self.sweep_dir / TRIALS, "".join(map(_line, trials)))
        write_atomic(self.sweep_dir / "incumbent.jsonl", "".join(map(_line, incumbents)))
        self.write_results(bests, trials)

    def write_results(self, bests: dict[str, Best | None], trials: list[TrialRecord]) -> None:
        """`optimization_results.yaml` (both rules' bests) and the incumbent's final config."""
        best = bests[self.incumbent_rule]
        if best is None:
            return
        trial, fitness = best
        record = next(r for r in trials if r.trial_id == trial.trial_id)

        def summary(rule_best: Best | None) -> dict[str, Any] | None:
            if rule_best is None:
                return None
            return {
                "trial_id": rule_best.trial.trial_id,
                "budget": rule_best.trial.budget,
                "value": self.sign * rule_best.fitness,
                "params": dict(rule_best.trial.config),
            }

        results = {
            "name": self.algorithm,
            "incumbent_rule": self.incumbent_rule,
            "best_params": dict(trial.config),
            "best_value": self.sign * fitness,
            "direction": record.direction,
            "trial_id": trial.trial_id,
            "budget": trial.budget,
            "overrides": record.overrides,
            # the incumbent's job folders: what its task wrote (hpo-rs: record and policy)
            "job_dirs": list(record.job_dirs),
            "full_budget_best": summary(bests["full_budget"]),
            "any_fidelity_best": summary(bests["any_fidelity"]),
        }
        write_atomic(
            self.sweep_dir / "optimization_results.yaml",
            OmegaConf.to_yaml(OmegaConf.create(results)),
        )
        self.write_final_config(record.overrides)


def progress_line(
    trials: list[TrialRecord],
    bests: dict[str, Best | None],
    sign: float,
    in_flight: int,
    total_steps: int | None,
    elapsed_s: float,
) -> str:
    """One line per finished trial: it, the best so far, the counts and the ETA.

    `trial 17 (b1 r2, 90) ok 3.21 | best 0.61 (t12, full) 0.55 (t9, any) | 18 done,
    2 in flight, 1 failed | 1,710 steps, 42% of plan, ETA 0:12`
    """
    record = trials[-1]
    spent = sum(r.cost for r in trials)
    value = "-" if record.value is None else f"{record.value:.4g}"
    parts = [
        f"trial {record.trial_id} (b{record.bracket} r{record.rung}, {record.budget:,}) "
        f"{record.status} {value}"
    ]
    shown = [
        f"{sign * best.fitness:.4g} (t{best.trial.trial_id}, {name})"
        for name, best in (("full", bests["full_budget"]), ("any", bests["any_fidelity"]))
        if best is not None
    ]
    parts.append("best " + (" ".join(shown) if shown else "none yet"))
    n_failed = sum(r.status != "ok" for r in trials)
    parts.append(f"{len(trials)} done, {in_flight} in flight, {n_failed} failed")
    steps = f"{spent:,} steps"
    if total_steps and spent:
        remaining = elapsed_s * max(0, total_steps - spent) / spent
        steps += f", {100 * spent / total_steps:.0f}% of plan, ETA {_clock(remaining)}"
    parts.append(steps)
    return " | ".join(parts)


def _hms(seconds: float) -> str:
    """h:mm:ss of a duration."""
    whole = int(seconds)
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def waiting_line(pending: Iterable[TrialState], now: float, last_result: float) -> str | None:
    """What a driver waiting for results says: jobs in flight, the oldest's age (None: none)."""
    running = [
        (r.started, st.trial.trial_id, r)
        for st in pending
        for r in st.runs
        if r.running_job is not None and r.started is not None
    ]
    if not running:
        return None
    started, trial_id, run = min(running, key=lambda item: item[0])
    return (
        f"waiting: {len(running)} job(s) in flight, no result for {_hms(now - last_result)}; "
        f"the oldest, job {run.job_id} (trial {trial_id}, seed {run.seed}), running for "
        f"{_hms(now - started)}"
    )
