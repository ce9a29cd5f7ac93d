"""The failure policy: whether a job is retried, what a trial's seeds add up to, when to abort.

Pure decisions over outcomes and the sweeper's config; the loop (`_loop.py`) journals and
applies them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._records import TrialRecord
from hydra_plugins.hpo_rs_sweeper._state import SeedRun
from hydra_plugins.hpo_rs_sweeper.config import FailureConf, SweeperConf


def should_retry(outcome: Outcome, attempt: int, conf: SweeperConf) -> bool:
    """A retryable failure within `failure.max_retries`.

    (A limit that cancels all work leaves no trial whose outcome could still come in.)
    """
    return not outcome.ok and outcome.retryable and attempt < conf.failure.max_retries


def fold_seeds(
    runs: Sequence[SeedRun], conf: SweeperConf, worst_raw: float | None
) -> tuple[float | None, float, str, tuple[float, ...], tuple[str, ...]]:
    """A finished trial's (raw value, fitness, status, seed values, errors) from its runs.

    The mean over seeds when every run succeeded with a finite mean; else the failure value
    (`failure.failed_value`: a number, or the worst raw value so far), with status `failed`
    (retryable: the sweep's health) or `infeasible` (the task refused the configuration).
    """
    outcomes = [r.outcome for r in runs if r.outcome is not None]
    values = [v for o in outcomes if o.ok for v in o.values]
    failed = [o for o in outcomes if not o.ok]
    mean, mean_error = math.nan, ""
    if not failed:  # finite values can still average to inf (1e308 twice): checked here
        with np.errstate(over="ignore", invalid="ignore"):
            mean = float(np.mean(values))
        if not math.isfinite(mean):
            mean_error = f"the mean of the seeds' values {list(values)} is {mean}, not finite"
    raw: float | None
    if failed or mean_error:
        given = conf.failure.failed_value
        raw = worst_raw if given == "worst" else float(given)
        # Infeasible: the task refused the configuration itself; it says nothing about
        # the health of the sweep, so it does not count towards the failure rate.
        retryable = bool(mean_error) or any(o.retryable for o in failed)
        status = "failed" if retryable else "infeasible"
    else:
        raw, status = mean, "ok"
    fitness = conf.sign * raw if raw is not None else conf.failed_fitness
    errors = (*(e for r in runs for e in r.errors), *([mean_error] if mean_error else []))
    return raw, fitness, status, tuple(values), errors


def too_many_failures(trials: Sequence[TrialRecord], policy: FailureConf) -> str | None:
    """Why the sweep must abort (failed trials above `max_failure_rate`), or None."""
    failed = [r for r in trials if r.status == "failed"]
    n = len(trials)
    if n < policy.min_trials or len(failed) <= policy.max_failure_rate * n:
        return None
    details = "; ".join(
        f"trial {r.trial_id}: {r.errors[-1] if r.errors else '?'}" for r in failed[:5]
    )
    return (
        f"sweep aborted: {len(failed)} of {n} trials failed, more than "
        f"max_failure_rate={policy.max_failure_rate}: {details}"
    )
