"""The one place that maps `env.name` to its adapter (config option name = registry key)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
from gymnasium.wrappers import TransformReward

from hpo_rs.envs import brax_envs, gymnasium_env, gymnax_env, wipe
from hpo_rs.envs.lunarlander import make_lunarlander
from hpo_rs.spec import EnvSpec
from hpo_rs.typed import ConfigError

EnvFactory = Callable[[EnvSpec, Mapping[str, float] | None], Any]
"""(spec, reward weights or None for the upstream reward) -> env reporting o_goal.

A Gymnasium env for the SBX trainer; a Brax env (o_goal from its metrics) for the Brax one; a
`GymnaxTask` (a shaped gymnax env and its parameters) for the rejax one.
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


def _as_written(env_cfg: Mapping[str, Any]) -> dict[str, Any]:
    return dict(env_cfg)


def _scale_gymnasium_reward(env: gym.Env[Any, Any], scale: float) -> gym.Env[Any, Any]:
    return TransformReward(env, lambda r: scale * float(r))


@dataclass(frozen=True)
class EnvAdapter:
    """How to build one environment family, check its config, and report derived reward values."""

    factory: EnvFactory
    # the `env` config section with every reward term's weight and range (a generic adapter
    # probes the env for its terms); before the run spec is built and the sweeper's space
    complete: Callable[[Mapping[str, Any]], dict[str, Any]] = _as_written
    validate: Callable[[EnvSpec], None] = _no_checks  # env-specific checks, before any training
    reward_facts: Callable[[EnvSpec], dict[str, Any]] = _no_facts  # for the run record
    scale_reward: Callable[[Any, float], Any] = _scale_gymnasium_reward  # alpha times the reward


def _lunarlander(spec: EnvSpec, weights: Mapping[str, float] | None) -> gym.Env[Any, Any]:
    return make_lunarlander(
        spec.id, spec.episode_steps, weights, spec.task_objective.time_limit, spec.kwargs
    )


ENVS: dict[str, EnvAdapter] = {
    "lunarlander": EnvAdapter(_lunarlander),
    "wipe": EnvAdapter(wipe.make_wipe, validate=wipe.validate, reward_facts=wipe.reward_facts),
    # any Gymnasium env whose reward is a sum of named terms (env=gymnasium env.id=...)
    "gymnasium": EnvAdapter(
        gymnasium_env.make_gymnasium,
        complete=gymnasium_env.complete,
        validate=gymnasium_env.validate,
        reward_facts=gymnasium_env.reward_facts,
    ),
    # any Brax env (env=brax env.name=...); Ant and Humanoid are two configurations of it
    "brax": EnvAdapter(
        brax_envs.make_brax_env,
        complete=brax_envs.complete,
        validate=brax_envs.validate,
        reward_facts=brax_envs.reward_facts,
        scale_reward=brax_envs.scale_reward,
    ),
    # any gymnax env (env=gymnax env.id=...), its reward and a terms function's terms in JAX
    "gymnax": EnvAdapter(
        gymnax_env.make_gymnax,
        complete=gymnax_env.complete,
        validate=gymnax_env.validate,
        reward_facts=gymnax_env.reward_facts,
        scale_reward=gymnax_env.scale_reward,
    ),
}


def _adapter(key: str, name: str) -> EnvAdapter:
    if key not in ENVS:
        raise ConfigError(
            f"`env.adapter` of env `{name}` is {key!r}; known: {', '.join(ENVS)} (your own "
            "environment: env=gymnasium env.id=<id>, env=brax env.name=<name> or env=gymnax "
            "env.id=<id>)"
        )
    return ENVS[key]


def env_adapter(spec: EnvSpec) -> EnvAdapter:
    """The adapter of `spec.adapter` (or, without one, of `spec.name`).

    Raises:
        ConfigError: for an env without an adapter, listing the known ones.
    """
    return _adapter(spec.adapter or spec.name, spec.name)


def complete_env(env_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The `env` config section completed by its adapter (every reward term's weight, range).

    Raises:
        ConfigError: for an unknown adapter, or what the adapter's probe refuses.
    """
    name = str(env_cfg.get("name"))
    return _adapter(str(env_cfg.get("adapter") or name), name).complete(env_cfg)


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
