"""A terms function for Gymnasium's MountainCar (discrete and continuous): the car's energy.

MountainCar's own reward (-1 per step, or the continuous version's action cost and goal
bonus) says nothing until the car reaches the flag, which a small budget rarely finds. A
potential-based term (Ng et al. 1999) on the car's mechanical energy, F = gamma * phi(s') -
phi(s) with phi = 1000 * (v^2 / 2 + 0.0025 / 3 * sin 3x) (the env's own dynamics: force
0.001, gravity 0.0025, height sin 3x / 3), rewards pumping energy into the swing without
changing which policies are optimal. `env.reward.terms_fn: hpo_rs.examples.mountain_car:energy`
adds it beside the own reward as the term `energy` (default weight 0: the own reward).
`energy_jax` is the same term in jax.numpy, for gymnax's MountainCar-v0 (`env=gymnax`,
`env.reward.terms_fn: hpo_rs.examples.mountain_car:energy_jax`), traced into the training.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

GAMMA = 0.99
"""The discount of the potential difference (SB3's default gamma)."""


def potential(obs: Any) -> float:
    """phi(s): 1000 x the car's kinetic plus potential energy per unit mass (observation x, v)."""
    position, velocity = float(obs[0]), float(obs[1])
    return 1000.0 * (velocity**2 / 2 + 0.0025 / 3 * math.sin(3 * position))


def energy(obs: Any, action: Any, next_obs: Any, info: Mapping[str, Any]) -> dict[str, float]:
    """The term `energy`: gamma * phi(next observation) - phi(observation)."""
    return {"energy": GAMMA * potential(next_obs) - potential(obs)}


def energy_jax(obs: Any, action: Any, next_obs: Any, info: Mapping[str, Any]) -> dict[str, Any]:
    """`energy` in jax.numpy (gymnax's observation is the same (x, v))."""
    import jax.numpy as jnp

    def phi(o: Any) -> Any:
        return 1000.0 * (o[1] ** 2 / 2 + 0.0025 / 3 * jnp.sin(3 * o[0]))

    return {"energy": GAMMA * phi(next_obs) - phi(obs)}
