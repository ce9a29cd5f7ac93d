"""Terms functions for gymnax envs, as a user writes them (`env.reward.terms_fn=jax_terms:...`).

Not a test module: the gymnax adapter's tests import these by name, the good and the broken.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp


def cart_terms(obs: Any, action: Any, next_obs: Any, info: Any) -> dict[str, Any]:
    """CartPole: the cart's distance from the centre and the pole's angle after the step."""
    return {"centre": -jnp.abs(next_obs[0]), "upright": -jnp.abs(next_obs[2])}


def not_a_mapping(obs: Any, action: Any, next_obs: Any, info: Any) -> Any:
    return next_obs[0]


def a_vector(obs: Any, action: Any, next_obs: Any, info: Any) -> dict[str, Any]:
    return {"position": next_obs}


def not_finite(obs: Any, action: Any, next_obs: Any, info: Any) -> dict[str, Any]:
    return {"log_speed": jnp.log(next_obs[1] - 1e6)}  # the log of a negative number


def not_traceable(obs: Any, action: Any, next_obs: Any, info: Any) -> dict[str, Any]:
    return {"python": float(next_obs[0]) if next_obs[0] > 0 else 0.0}  # a branch on a tracer


def own_name(obs: Any, action: Any, next_obs: Any, info: Any) -> dict[str, Any]:
    return {"reward": next_obs[0]}
