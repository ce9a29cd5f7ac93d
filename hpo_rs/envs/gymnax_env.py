"""Any gymnax environment (`env=gymnax env.id=<id>`), its reward a sum of named terms, in JAX.

The env's own reward is the term `reward` (base weight 1); a jittable terms function
(`env.reward.terms_fn: package.module:function`, `(obs, action, next_obs, info) -> {term:
scalar}`, arrays in) adds terms beside it (base weight 0). The shaped reward is
`alpha * (reward + sum_k (w_k - base_k) * term_k)`, so at the base weights it is the env's
own reward bit for bit. The weights and alpha are leaves of the env's parameters
(`ShapedParams`), not constants of the program: configurations that differ only in their
weights compile to one program (`hpo_rs.algos.rejax_trainer`). A jitted probe checks the
terms function before anything trains. o_goal is the own, unshaped return.
"""

from __future__ import annotations

import difflib
import functools
import json
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hpo_rs.envs.reward_terms import (
    OWN_REWARD_TERM,
    DiscoveredTerms,
    complete_reward,
    discover,
    discovered_facts,
    load_function,
)
from hpo_rs.spec import EnvSpec
from hpo_rs.typed import ConfigError

PROBE_STEPS = 16
"""Jitted random-action steps on which the probe checks every term is a finite scalar."""

GYMNAX_INT64_WARNING = "Explicitly requested dtype int64 requested in astype is not available"
"""What gymnax's `Discrete.sample` makes JAX say (it asks for int64; JAX keeps int32)."""

NORMALIZATIONS = ("none", "l1")
TASK_OBJECTIVES = ("return",)


def _make_inner(env_id: str, kwargs: Mapping[str, Any]) -> tuple[Any, Any]:
    """The gymnax env and default parameters of `env_id`, or a ConfigError with close ids."""
    import gymnax

    known = list(gymnax.registered_envs)
    if env_id not in known:
        close = difflib.get_close_matches(env_id, known, n=5)
        raise ConfigError(
            f"`env.id` {env_id!r} is no gymnax environment"
            + (f"; did you mean: {', '.join(close)}?" if close else "")
            + f" (registered: {', '.join(known)})"
        )
    try:
        env, params = gymnax.make(env_id, **dict(kwargs))
        return env, params
    except TypeError as err:
        raise ConfigError(f"`env.kwargs` for gymnax env `{env_id}`: {err}") from err


def _terms_function(path: str | None) -> Any:
    return None if path is None else load_function(path, "env.reward.terms_fn")


@functools.lru_cache(maxsize=32)
def shaped_env(env_id: str, kwargs: str, terms_fn: str | None) -> Any:
    """The `ShapedEnv` of an env id, its constructor arguments (JSON) and terms function.

    Cached: one object per distinct env. It is a static argument of every jitted program, so
    equal envs must be the same object for programs to be shared.
    """
    inner, params = _make_inner(env_id, json.loads(kwargs))
    function = _terms_function(terms_fn)
    names = _probe_names(inner, params, function, terms_fn)
    from hpo_rs.envs.gymnax_shaped import ShapedEnv  # JAX and flax: on first use

    return ShapedEnv(inner, params, function, names)


def _probe_names(inner: Any, params: Any, function: Any, path: str | None) -> tuple[str, ...]:
    """The terms function's names, checked by a jitted probe: finite scalars, no clash.

    Raises:
        ConfigError: naming the function and what is wrong (it does not trace, returns no
            mapping, a term is no scalar or not finite, a term is called `reward`).
    """
    if function is None:
        return ()
    import jax
    import jax.numpy as jnp

    key = "env.reward.terms_fn"

    def step(carry: Any, step_key: Any) -> Any:
        obs, state = carry
        action_key, env_key = jax.random.split(step_key)
        action = inner.action_space(params).sample(action_key)
        next_obs, next_state, _, _, info = inner.step(env_key, state, action, params)
        return (next_obs, next_state), function(obs, action, next_obs, info)

    def probe(rng: Any) -> Any:
        reset_key, steps_key = jax.random.split(rng)
        start = inner.reset(reset_key, params)
        return jax.lax.scan(step, start, jax.random.split(steps_key, PROBE_STEPS))[1]

    try:
        with warnings.catch_warnings():  # gymnax samples a Discrete action as int64 (x64 off)
            warnings.filterwarnings("ignore", GYMNAX_INT64_WARNING, UserWarning)
            terms = jax.jit(probe)(jax.random.PRNGKey(0))
    except Exception as err:  # what a user's function raises while traced is theirs
        raise ConfigError(
            f"`{key}` {path}: it does not run under jax.jit on gymnax env arrays "
            f"(obs, action, next_obs, info): {type(err).__name__}: {err}"
        ) from err
    if not isinstance(terms, Mapping) or not terms:
        raise ConfigError(
            f"`{key}` {path} returned {type(terms).__name__}; it must return a non-empty "
            "mapping of term name -> scalar"
        )
    for name, values in terms.items():
        if name == OWN_REWARD_TERM:
            raise ConfigError(
                f"`{key}` {path} returns a term {OWN_REWARD_TERM!r}: that name is the env's own "
                "reward; call it something else"
            )
        shape = tuple(values.shape[1:])
        if shape not in ((), (1,)):
            raise ConfigError(
                f"`{key}` {path}: term {name!r} has shape {shape}; a term must be a scalar"
            )
        if not bool(jnp.all(jnp.isfinite(values))):
            raise ConfigError(
                f"`{key}` {path}: term {name!r} is not a finite number on the probe's "
                f"{PROBE_STEPS} random steps"
            )
    return tuple(str(n) for n in terms)


def _env_of(env_id: Any, kwargs: Mapping[str, Any] | None, terms_fn: str | None) -> Any:
    return shaped_env(str(env_id), json.dumps(dict(kwargs or {}), sort_keys=True), terms_fn)


def _probe(key: Mapping[str, Any]) -> DiscoveredTerms:
    env = _env_of(key["id"], key["kwargs"], key["terms_fn"])
    return DiscoveredTerms({t: float(b) for t, b in zip(env.terms, env.base.tolist(), strict=True)})


def complete(env_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The `env` section with a weight and range for the own reward and every probed term.

    Raises:
        ConfigError: for an unknown id, a broken terms function, or weights of unknown terms.
    """
    reward = env_cfg.get("reward") or {}
    if reward.get("terms") is not None:
        raise ConfigError(
            "`env.reward.terms` is for Gymnasium and Brax envs, whose steps report their "
            "terms; a gymnax env's terms are its own reward and what `env.reward.terms_fn` "
            "returns"
        )
    key = {k: env_cfg.get(k) for k in ("id", "kwargs")} | {"terms_fn": reward.get("terms_fn")}
    terms = discover(_probe, key)
    return {**env_cfg, "reward": complete_reward(reward, terms)}


def validate(spec: EnvSpec) -> None:
    """gymnax-specific checks, before anything is compiled.

    Raises:
        ConfigError: for options, an unsupported normalisation or task objective.
    """
    if spec.options:
        raise ConfigError(f"env `{spec.name}` takes no `env.options`, got {sorted(spec.options)}")
    if spec.reward.normalization not in NORMALIZATIONS:
        raise ConfigError(
            f"`env.reward.normalization` is {spec.reward.normalization!r} for gymnax env "
            f"`{spec.name}`; allowed: {', '.join(NORMALIZATIONS)}"
        )
    if spec.task_objective.name not in TASK_OBJECTIVES:
        raise ConfigError(
            f"`env.task_objective.name` is {spec.task_objective.name!r} for gymnax env "
            f"`{spec.name}`; allowed: {', '.join(TASK_OBJECTIVES)} (the own return)"
        )


@dataclass(frozen=True)
class GymnaxTask:
    """A shaped gymnax env and the parameters one training uses (weights, alpha, length)."""

    env: Any  # ShapedEnv: static, shared by every program of this env
    params: Any  # ShapedParams: traced

    @property
    def episode_steps(self) -> int:
        """The episode's step limit, as a Python int (a scan's length)."""
        return int(self.params.inner.max_steps_in_episode)


def make_gymnax(spec: EnvSpec, weights: Mapping[str, float] | None) -> GymnaxTask:
    """The env of `spec` with `weights` (None: the default weights, the canonical reward)."""
    env = _env_of(spec.id, spec.kwargs, spec.reward.terms_fn)
    params = env.params(spec.reward.defaults if weights is None else weights)
    if spec.max_episode_steps is not None:
        inner = params.inner.replace(max_steps_in_episode=int(spec.max_episode_steps))
        params = params.replace(inner=inner)
    return GymnaxTask(env, params)


def scale_reward(task: GymnaxTask, scale: float) -> GymnaxTask:
    """The shaped reward times alpha: a parameter, not a wrapper (one program for any alpha)."""
    import jax.numpy as jnp

    return GymnaxTask(task.env, task.params.replace(scale=jnp.float32(scale)))


def reward_facts(spec: EnvSpec) -> dict[str, Any]:
    """The record's account of the terms and weights."""
    return discovered_facts(spec.reward)
