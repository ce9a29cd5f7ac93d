"""Significance as the paper did it, plus interval estimates beyond it.

Pairwise test of the best cell against each other cell of a column: z-normalise the pooled
per-training values, fit `value ~ experiment` with a random intercept per group by REML, drop
points whose conditional residual lies more than 2 sd from the mean residual, refit, and take
the Wald p-value of the experiment effect. White's test (LM p-value) and Shapiro-Wilk run on
the refit's residuals.

The fit uses Powell's method: with these data the group variance often sits at zero, where
statsmodels' default L-BFGS stops on the boundary and cannot predict random effects; Powell
reproduces the paper's numbers (PPO LunarLander base/dehb vs dehb/dehb: p = 8.1e-06,
White p = 0.006, 4 outliers).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.stats.diagnostic import het_white
from statsmodels.tools.sm_exceptions import ConvergenceWarning

GROUPINGS = ("run", "paper")
OUTLIER_SD = 2.0


@dataclass(frozen=True)
class PairTest:
    """Result of one pairwise mixed-effects test."""

    p_value: float
    p_white: float
    p_shapiro: float
    n_outliers: int


def _fit(frame: pd.DataFrame) -> tuple[float, npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    with warnings.catch_warnings():
        # Boundary fits (zero group variance) are expected here and handled; see module doc.
        # (The filters only choose which warnings are silenced: `no mutate` keeps mutmut to
        # what changes a result. reml=True is statsmodels' default; scipy reads the method's
        # name in any case.)
        # pragma: no mutate start
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.filterwarnings("ignore", message=".*random effects covariance is singular.*")
        result = smf.mixedlm("value ~ experiment", frame, groups=frame["group"]).fit(
            reml=True, method="powell"
        )
        residuals = np.asarray(result.resid, dtype=float)
        # pragma: no mutate end
    p_value = float(result.pvalues["experiment[T.b]"])
    return p_value, residuals, np.asarray(result.model.exog, dtype=float)  # pragma: no mutate


def mixed_effects_test(
    a: npt.ArrayLike, b: npt.ArrayLike, groups_a: Sequence[str], groups_b: Sequence[str]
) -> PairTest:
    """Pairwise LME test of two cells' per-training values (see the module docstring).

    Args:
        a: per-training values of the first (best) cell.
        b: per-training values of the other cell.
        groups_a: the random-intercept group label of each value of `a`.
        groups_b: the same for `b`.

    Raises:
        ValueError: if either cell is empty or the lengths differ.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)  # pragma: no mutate
    if a.size == 0 or b.size == 0 or a.size != len(groups_a) or b.size != len(groups_b):
        raise ValueError("both cells need values, one group label per value")
    values = np.concatenate([a, b])
    spread = values.std()
    if spread == 0:  # identical constant cells: no difference to detect
        return PairTest(1.0, math.nan, math.nan, 0)
    # Centred and scaled for the optimiser: the fit is invariant to both, and the two
    # experiments' labels need only differ and sort a before b.
    frame = pd.DataFrame(
        {
            "value": (values - values.mean()) / spread,  # pragma: no mutate
            "experiment": ["a"] * a.size + ["b"] * b.size,  # pragma: no mutate
            "group": [*map(str, groups_a), *map(str, groups_b)],
        }
    )
    _, residuals, _ = _fit(frame)
    keep = within_outlier_bound(residuals)
    cleaned = frame[keep]
    p_value, residuals, exog = _fit(cleaned)
    with warnings.catch_warnings():
        # A binary regressor's square duplicates it: White's auxiliary design is rank-deficient
        # by construction, as in the paper's computation (whose p-values this reproduces).
        warnings.filterwarnings("ignore", message=".*rank-deficient.*")  # pragma: no mutate
        p_white = float(het_white(residuals, exog)[1])
    return PairTest(p_value, p_white, normality_p(residuals), int((~keep).sum()))


def within_outlier_bound(residuals: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """The residuals kept: at most OUTLIER_SD sd from the mean residual (the paper's rule)."""
    kept: npt.NDArray[np.bool_] = (
        np.abs(residuals - residuals.mean()) <= OUTLIER_SD * residuals.std()
    )
    return kept


def normality_p(residuals: npt.NDArray[np.float64]) -> float:
    """Shapiro-Wilk's p-value of the residuals; NaN below the three values it needs."""
    return float(stats.shapiro(residuals).pvalue) if residuals.size >= 3 else math.nan


def interquartile_mean(values: npt.ArrayLike, axis: int = -1) -> npt.NDArray[np.float64] | float:
    """Mean of the middle 50% of the values along `axis` (rliable's IQM; a 25% trimmed mean)."""
    # dtype=float below and in the two functions after it: the values are numbers, whose means,
    # comparisons and draws are the same as floats (a mutant dropping it is not a bug)
    values = np.asarray(values, dtype=float)  # pragma: no mutate
    result = stats.trim_mean(values, 0.25, axis=axis)
    if np.ndim(result) == 0:
        return float(result)
    return np.asarray(result, dtype=float)  # pragma: no mutate


def stratified_resamples(
    strata: Sequence[npt.ArrayLike], reps: int, rng: np.random.Generator
) -> npt.NDArray[np.float64]:
    """`reps` bootstrap samples, shape (reps, total size), resampled within each stratum.

    Every replicate keeps each optimisation run's share of trainings.
    """
    arrays = [np.asarray(s, dtype=float) for s in strata]  # pragma: no mutate
    return np.concatenate([s[rng.integers(0, s.size, (reps, s.size))] for s in arrays], axis=1)


def probability_of_improvement(
    x: npt.ArrayLike, y: npt.ArrayLike, maximize: bool
) -> npt.NDArray[np.float64] | float:
    """P(X better than Y) for one draw of each, ties counting half (rliable's estimator).

    `x` and `y` may carry leading batch dimensions (bootstrap replicates); the last axis holds
    the values.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)  # pragma: no mutate
    diff = x[..., :, None] - y[..., None, :]
    if not maximize:
        diff = -diff
    result = ((diff > 0).sum(axis=(-2, -1)) + 0.5 * (diff == 0).sum(axis=(-2, -1))) / (
        x.shape[-1] * y.shape[-1]
    )
    if np.ndim(result) == 0:
        return float(result)
    return np.asarray(result, dtype=float)  # pragma: no mutate
