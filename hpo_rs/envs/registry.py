"""The one place that maps `env.name` to a factory (config option name = registry key)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Literal

import gymnasium as gym
from gymnasium.wrappers import TransformReward

from hpo_rs.envs.lunarlander import make_lunarlander
from hpo_rs.spec import EnvSpec

EnvFactory = Callable[[EnvSpec, Mapping[str, float] | None], gym.Env[Any, Any]]
"""(spec, reward weights or None for the upstream reward) -> env reporting o_goal."""


def _lunarlander(spec: EnvSpec, weights: Mapping[str, float] | None) -> gym.Env[Any, Any]:
    return make_lunarlander(
        spec.id, spec.max_episode_steps, weights, spec.task_objective.time_limit
    )


ENV_FACTORIES: dict[str, EnvFactory] = {"lunarlander": _lunarlander}


def make_env(spec: EnvSpec, *, reward: Literal["shaped", "canonical"]) -> gym.Env[Any, Any]:
    """Build the env of `spec`.

    Args:
        spec: the environment spec.
        reward: `shaped` (training: the spec's weights times alpha) or `canonical` (evaluation:
            the upstream default reward, so the episode return is the default-shaped return).

    Raises:
        KeyError: for an env name without a factory, listing the known ones.
    """
    if spec.name not in ENV_FACTORIES:
        raise KeyError(
            f"no env factory for `env.name={spec.name}`; known: {', '.join(ENV_FACTORIES)}"
        )
    factory = ENV_FACTORIES[spec.name]
    if reward == "canonical":
        return factory(spec, None)
    env = factory(spec, spec.reward.weights)
    if spec.reward.scale != 1.0:
        scale = spec.reward.scale
        env = TransformReward(env, lambda r: scale * float(r))
    return env
