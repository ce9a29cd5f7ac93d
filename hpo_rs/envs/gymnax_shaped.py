"""The shaped gymnax env (`env=gymnax`): the own reward and a terms function's terms, weighted.

`ShapedParams` holds the weights and alpha as leaves, so they are inputs of a jitted
program, not constants; `ShapedEnv` is static (one object per env, `gymnax_env.shaped_env`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from hpo_rs.envs.reward_terms import OWN_REWARD_TERM


@struct.dataclass
class ShapedParams:
    """The inner env's parameters, the term weights (in the env's order) and alpha."""

    inner: Any
    weights: Any  # (n_terms,) float32: the own reward's weight first
    scale: Any = 1.0

    @property
    def max_steps_in_episode(self) -> Any:
        """The inner env's episode limit (rejax's default evaluation reads it here)."""
        return self.inner.max_steps_in_episode


@struct.dataclass
class ShapedState:
    """The inner env's state and its observation."""

    inner: Any
    obs: Any  # the observation of `inner`: what the terms function sees as `obs`


class ShapedEnv:
    """A gymnax-API env (reset, step with auto-reset, spaces) with the shaped reward."""

    def __init__(self, inner: Any, params: Any, function: Any, names: tuple[str, ...]):
        self.inner = inner
        self.inner_params = params
        self.function = function
        self.terms = (OWN_REWARD_TERM, *names)
        self.base = jnp.asarray([1.0] + [0.0] * len(names), dtype=jnp.float32)

    def __deepcopy__(self, memo: dict[int, Any]) -> ShapedEnv:
        """Itself: immutable, and a static argument of jitted programs.

        rejax's `create` deep-copies its config, which would give every agent a program of
        its own.
        """
        return self

    def params(self, weights: Mapping[str, float], scale: float = 1.0) -> Any:
        """Parameters with these weights (every term named) and alpha."""
        vector = jnp.asarray([float(weights[t]) for t in self.terms], dtype=jnp.float32)
        return ShapedParams(self.inner_params, vector, jnp.float32(scale))

    @property
    def default_params(self) -> Any:
        """The base weights (the own reward alone), alpha 1."""
        return self.params(dict(zip(self.terms, self.base.tolist(), strict=True)))

    @property
    def name(self) -> str:
        """The inner env's id."""
        return str(self.inner.name)

    def action_space(self, params: Any = None) -> Any:
        """The inner env's action space."""
        return self.inner.action_space(self.inner_params if params is None else params.inner)

    def observation_space(self, params: Any = None) -> Any:
        """The inner env's observation space."""
        inner = self.inner_params if params is None else params.inner
        return self.inner.observation_space(inner)

    def reset(self, key: Any, params: Any) -> tuple[Any, Any]:
        """The inner env's reset; the state keeps the observation."""
        obs, state = self.inner.reset_env(key, params.inner)
        return obs, ShapedState(state, obs)

    def transition(self, key: Any, state: Any, action: Any, params: Any) -> Any:
        """One step without reset: next obs, state, shaped reward, own reward, done, info."""
        next_obs, inner, reward, done, info = self.inner.step_env(
            key, state.inner, action, params.inner
        )
        terms = [reward]
        if self.function is not None:
            extra = self.function(state.obs, action, next_obs, info)
            terms += [jnp.reshape(extra[t], ()) for t in self.terms[1:]]
        values = jnp.stack([jnp.asarray(t, dtype=jnp.float32) for t in terms])
        own = values[0]
        shaped = params.scale * (own + jnp.dot(params.weights - self.base, values))
        return next_obs, ShapedState(inner, next_obs), shaped, own, done, info

    def step(self, key: Any, state: Any, action: Any, params: Any) -> Any:
        """The gymnax step: the transition, then a reset where the episode ended."""
        step_key, reset_key = jax.random.split(key)
        next_obs, next_state, shaped, _, done, info = self.transition(
            step_key, state, action, params
        )
        reset_obs, reset_state = self.reset(reset_key, params)
        state = jax.tree.map(lambda a, b: jax.lax.select(done, a, b), reset_state, next_state)
        obs = jax.lax.select(done, reset_obs, next_obs)
        return obs, state, shaped, done, info
