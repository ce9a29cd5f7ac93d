"""Multi-fidelity test problems for the DEHB quality benchmark (`make bench-dehb`).

Imports nothing but numpy and the standard library, because the same file also runs inside
the isolated `dehb` 0.1.2 environment: both optimisers see the very same functions. A
problem maps a typed configuration and a fidelity z in (0, 1] (z = budget / max budget) to
an observed value (minimised; noisy where the problem says so); `true` is the noise-free
value at z = 1, and `optimum` its known minimum, so regret = true(best) - optimum.

Sources: Branin, Hartmann-3 and Hartmann-6 with the fidelity biases of Kandasamy et al.
2017 (BOCA), as DEHB's own paper uses them (mfh3, mfh6); the rest are built here to isolate
one difficulty each: noise, a mixed space, an optimum that moves with the fidelity, and a
basin that only wins at the full budget (ranks that invert, as a learning rate that looks
good early and diverges late).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

Param = tuple[str, str, tuple[Any, ...]]  # (name, float|logfloat|int|cat, bounds or choices)


@dataclass(frozen=True)
class Problem:
    """One benchmark problem; `observe(config, z, rng)` is what an optimiser is told."""

    name: str
    kind: str  # what it tests, for the printed table
    params: tuple[Param, ...]
    value: Callable[[dict[str, Any], float], float]  # noise-free value at fidelity z
    optimum: float
    noise_sd: float = 0.0  # observation noise at z = 1 (scaled by 1 + (1 - z))

    def observe(self, config: dict[str, Any], z: float, rng: np.random.Generator) -> float:
        noise = self.noise_sd * (2.0 - z) * rng.standard_normal() if self.noise_sd else 0.0
        return self.value(config, z) + noise

    def true(self, config: dict[str, Any]) -> float:
        return self.value(config, 1.0)


def _vector(config: dict[str, Any], names: list[str]) -> np.ndarray:
    return np.array([float(config[n]) for n in names])


def branin(config: dict[str, Any], z: float) -> float:
    """BOCA's multi-fidelity Branin on [-5, 10] x [0, 15]; minimum 0.397887 at z = 1."""
    x1, x2 = float(config["x1"]), float(config["x2"])
    b = 5.1 / (4 * math.pi**2) - 0.01 * (1 - z)
    c = 5 / math.pi - 0.1 * (1 - z)
    t = 1 / (8 * math.pi) + 0.05 * (1 - z)
    return (x2 - b * x1**2 + c * x1 - 6) ** 2 + 10 * (1 - t) * math.cos(x1) + 10


_H_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
_H3_A = np.array([[3.0, 10, 30], [0.1, 10, 35], [3.0, 10, 30], [0.1, 10, 35]])
_H3_P = 1e-4 * np.array(
    [[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547], [381, 5743, 8828]]
)
_H6_A = np.array(
    [
        [10, 3, 17, 3.5, 1.7, 8],
        [0.05, 10, 17, 0.1, 8, 14],
        [3, 3.5, 1.7, 10, 17, 8],
        [17, 8, 0.05, 10, 0.1, 14],
    ]
)
_H6_P = 1e-4 * np.array(
    [
        [1312, 1696, 5569, 124, 8283, 5886],
        [2329, 4135, 8307, 3736, 1004, 9991],
        [2348, 1451, 3522, 2883, 3047, 6650],
        [4047, 8828, 8732, 5743, 1091, 381],
    ]
)


def _hartmann(x: np.ndarray, z: float, a: np.ndarray, p: np.ndarray) -> float:
    """BOCA's fidelity bias: alpha' = alpha - 0.1 (1 - z) (mfh3 / mfh6 of DEHB's paper)."""
    alpha = _H_ALPHA - 0.1 * (1 - z)
    return float(-np.sum(alpha * np.exp(-np.sum(a * (x - p) ** 2, axis=1))))


def hartmann3(config: dict[str, Any], z: float) -> float:
    return _hartmann(_vector(config, ["x0", "x1", "x2"]), z, _H3_A, _H3_P)


def hartmann6(config: dict[str, Any], z: float) -> float:
    return _hartmann(_vector(config, [f"x{i}" for i in range(6)]), z, _H6_A, _H6_P)


def rosenbrock8(config: dict[str, Any], z: float) -> float:
    """log(1 + Rosenbrock) on [-2, 2]^8 with a fidelity bias that vanishes at z = 1."""
    x = _vector(config, [f"x{i}" for i in range(8)])
    rosen = float(np.sum(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2))
    return math.log1p(rosen) + (1 - z) * float(np.mean(np.sin(3 * x)))


_CATEGORY_OFFSET = {"adam": 0.0, "sgd": 0.6, "rmsprop": 0.3, "adagrad": 0.45}


def mixed(config: dict[str, Any], z: float) -> float:
    """A categorical, an integer, a float and a log-float; minimum 0 at adam, 11, 0.3, 10^-2.5.

    At low fidelity rmsprop looks nearly as good as adam (its penalty grows with z).
    """
    category = str(config["optimizer"])
    offset = _CATEGORY_OFFSET[category] * (z if category == "rmsprop" else 1.0)
    layers = (int(config["layers"]) - 11) / 15
    x = float(config["dropout"]) - 0.3
    lr = (math.log10(float(config["lr"])) + 2.5) / 1.5
    return offset + layers**2 + x**2 + lr**2 + (1 - z) * 0.2 * math.sin(5 * x)


def shifted(config: dict[str, Any], z: float) -> float:
    """An optimum that moves with the fidelity: at z = 1 it is at 0.75^4, at z -> 0 at 0.25^4.

    Low budgets pull the search towards the wrong corner; a cosine ripple adds local minima.
    """
    x = _vector(config, [f"x{i}" for i in range(4)])
    centre = 0.75 - 0.5 * (1 - z)
    d = x - centre
    return float(4 * np.sum(d**2) + 0.1 * np.sum(1 - np.cos(6 * math.pi * d)))


def inverted(config: dict[str, Any], z: float) -> float:
    """Two basins whose ranks invert: A (depth 0.5) wins at every budget below the full one.

    B reaches 0 only at z = 1 (1.5 (1 - z) above it before), as a configuration that trains
    slowly but ends best.
    """
    x = _vector(config, [f"x{i}" for i in range(3)])
    basin_a = 0.5 + 8 * float(np.sum((x - 0.2) ** 2))
    basin_b = 1.5 * (1 - z) + 8 * float(np.sum((x - 0.8) ** 2))
    return min(basin_a, basin_b)


def _floats(names: list[str], low: float, high: float) -> tuple[Param, ...]:
    return tuple((n, "float", (low, high)) for n in names)


PROBLEMS: dict[str, Problem] = {
    p.name: p
    for p in [
        Problem(
            "branin",
            "smooth 2-d",
            (("x1", "float", (-5.0, 10.0)), ("x2", "float", (0.0, 15.0))),
            branin,
            0.397887,
        ),
        Problem(
            "hartmann3", "smooth 3-d", _floats(["x0", "x1", "x2"], 0.0, 1.0), hartmann3, -3.862782
        ),
        Problem(
            "hartmann6", "6-d", _floats([f"x{i}" for i in range(6)], 0.0, 1.0), hartmann6, -3.322368
        ),
        Problem(
            "hartmann6_noisy",
            "6-d, noisy",
            _floats([f"x{i}" for i in range(6)], 0.0, 1.0),
            hartmann6,
            -3.322368,
            noise_sd=0.1,
        ),
        Problem(
            "rosenbrock8_noisy",
            "8-d, noisy",
            _floats([f"x{i}" for i in range(8)], -2.0, 2.0),
            rosenbrock8,
            0.0,
            noise_sd=0.2,
        ),
        Problem(
            "mixed",
            "categorical/int/float",
            (
                ("optimizer", "cat", ("adam", "sgd", "rmsprop", "adagrad")),
                ("layers", "int", (1, 32)),
                ("dropout", "float", (0.0, 1.0)),
                ("lr", "logfloat", (1e-5, 1e-1)),
            ),
            mixed,
            0.0,
        ),
        Problem(
            "shifted",
            "misleading: optimum moves",
            _floats([f"x{i}" for i in range(4)], 0.0, 1.0),
            shifted,
            0.0,
        ),
        Problem(
            "inverted",
            "misleading: ranks invert",
            _floats(["x0", "x1", "x2"], 0.0, 1.0),
            inverted,
            0.0,
        ),
    ]
}
