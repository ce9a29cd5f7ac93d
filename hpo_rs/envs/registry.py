"""The one place that maps `env.name` to its adapter (config option name = registry key)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
from gymnasium.wrappers import TransformReward

from hpo_rs.envs import brax_envs, wipe
from hpo_rs.envs.lunarlander import make_lunarlander
from hpo_rs.spec import EnvSpec
from hpo_rs.typed import ConfigError

EnvFactory = Callable[[EnvSpec, Mapping[str, float] | None], Any]
"""(spec, reward weights or None for the upstream reward) -> env reporting o_goal.

A Gymnasium env for the SBX trainer; a Brax env (o_goal from its metrics) for the Brax one.
alpha is not the factory's business: `make_env` applies it, through the adapter's
`scale_reward`.
"""


def _no_checks(spec: EnvSpec) -> None:
    if spec.options:
        raise ConfigError(f"env `{spec.name}` takes no `env.options`, got {sorted(spec.options)}")
    if spec.reward.normalization != "none":
        raise ConfigError(
            f"`env.reward.normalization` is {spec.reward.normalization!r} for env "
            f"`{spec.name}`; allowed: none"
        )


def _no_facts(spec: EnvSpec) -> dict[str, Any]:
    return {}


def _scale_gymnasium_reward(env: gym.Env[Any, Any], scale: float) -> gym.Env[Any, Any]:
    return TransformReward(env, lambda r: scale * float(r))


@dataclass(frozen=True)
class EnvAdapter:
    """How to build one environment family, check its config, and report derived reward values."""

    factory: EnvFactory
    validate: Callable[[EnvSpec], None] = _no_checks  # env-specific checks, before any training
    reward_facts: Callable[[EnvSpec], dict[str, Any]] = _no_facts  # for the run record
    scale_reward: Callable[[Any, float], Any] = _scale_gymnasium_reward  # alpha times the reward


def _lunarlander(spec: EnvSpec, weights: Mapping[str, float] | None) -> gym.Env[Any, Any]:
    return make_lunarlander(
        spec.id, spec.max_episode_steps, weights, spec.task_objective.time_limit
    )


ENVS: dict[str, EnvAdapter] = {
    "lunarlander": EnvAdapter(_lunarlander),
    "wipe": EnvAdapter(wipe.make_wipe, validate=wipe.validate, reward_facts=wipe.reward_facts),
    **{
        name: EnvAdapter(
            brax_envs.make_brax_env,
            validate=brax_envs.validate,
            reward_facts=brax_envs.reward_facts,
            scale_reward=brax_envs.scale_reward,
        )
        for name in ("ant", "humanoid")
    },
}


def env_adapter(spec: EnvSpec) -> EnvAdapter:
    """The adapter of `spec.env.name`.

    Raises:
        ConfigError: for an env name without an adapter, listing the known ones.
    """
    if spec.name not in ENVS:
        raise ConfigError(f"`env.name` is {spec.name!r}; known: {', '.join(ENVS)}")
    return ENVS[spec.name]


def make_env(spec: EnvSpec, *, reward: Literal["shaped", "canonical"]) -> Any:
    """Build the env of `spec`: the one place where weights and alpha meet the env.

    Args:
        spec: the environment spec.
        reward: `shaped` (training: the spec's effective weights times alpha) or `canonical`
            (evaluation: the upstream default reward, so the episode return is the
            default-shaped return).

    Returns:
        A Gymnasium env (SBX) or a Brax env (Brax), as the env's factory builds it.
    """
    adapter = env_adapter(spec)
    if reward == "canonical":
        return adapter.factory(spec, None)
    env = adapter.factory(spec, spec.reward.effective_weights)
    if spec.reward.scale != 1.0:
        env = adapter.scale_reward(env, spec.reward.scale)
    return env
