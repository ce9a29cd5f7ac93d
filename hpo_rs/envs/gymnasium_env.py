"""Any Gymnasium environment whose reward is a sum of named terms: `env=gymnasium env.id=<id>`.

The terms come from the step's `info` (the keys `reward_*` by default, or `env.reward.terms`),
as the MuJoCo v5 environments report them, or from the user's terms function
(`env.reward.terms_fn: package.module:function`, called with (observation, action, next
observation, info) and returning term -> value), beside the own reward as the term `reward`.
A short seeded probe rollout, before anything is trained, learns the terms and checks that they
sum to the reward; the shaped reward is `hpo_rs.envs.reward_terms.shaped_reward`. o_goal is the
environment's own, unshaped return, an `info` key's aggregate over the episode, or the user's
function of the episode. Nothing of Gymnasium is copied; the environment's own constructor
arguments pass through (`env.kwargs`).
"""

from __future__ import annotations

import difflib
import functools
import json
from collections.abc import Callable, Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from hpo_rs.envs.reward_terms import (
    DEFAULT_TERM_PATTERN,
    OWN_REWARD_TERM,
    DiscoveredTerms,
    as_number,
    check_sum,
    complete_reward,
    load_function,
    shaped_reward,
)
from hpo_rs.evaluation import O_GOAL_INFO_KEY
from hpo_rs.spec import EnvSpec, TaskObjectiveSpec
from hpo_rs.typed import ConfigError

PROBE_STEPS = 200
"""Random-action steps of the probe rollout (seeded; resets at every episode end)."""

OBJECTIVES = ("return", "info", "function")
"""`env.task_objective.name`: the own unshaped return, an info key's aggregate, a function."""

AGGREGATES: Mapping[str, Callable[[list[float]], float]] = {
    "last": lambda values: values[-1],
    "sum": lambda values: float(np.sum(values)),
    "mean": lambda values: float(np.mean(values)),
    "max": lambda values: float(np.max(values)),
    "min": lambda values: float(np.min(values)),
}

TermsFn = Callable[[Any, Any, Any, Mapping[str, Any]], Mapping[str, Any]]


def make_upstream(env_id: str, max_episode_steps: int | None, kwargs: Mapping[str, Any]) -> Any:
    """`gym.make` of the id with its own constructor arguments.

    Raises:
        ConfigError: for an id Gymnasium does not know (naming close matches) or arguments
            its constructor refuses.
    """
    arguments: dict[str, Any] = dict(kwargs)
    if max_episode_steps is not None:
        arguments["max_episode_steps"] = max_episode_steps
    try:
        return gym.make(env_id, **arguments)
    except gym.error.Error as err:
        close = difflib.get_close_matches(env_id, list(gym.registry), n=5, cutoff=0.6)
        hint = f"; close matches: {', '.join(close)}" if close else ""
        raise ConfigError(f"`env.id` is {env_id!r}: {err}{hint}") from err
    except TypeError as err:
        raise ConfigError(f"`env.kwargs` {dict(kwargs)} for `{env_id}`: {err}") from err


class _TermSource:
    """One step's terms: `info` keys, or the own reward plus a terms function's terms."""

    def __init__(self, names: tuple[str, ...] | None, function_path: str | None) -> None:
        self.names = names
        self.function_path = function_path
        self.function: TermsFn | None = (
            None if function_path is None else load_function(function_path, "env.reward.terms_fn")
        )

    def __call__(
        self, obs: Any, action: Any, next_obs: Any, info: Mapping[str, Any], reward: float
    ) -> dict[str, float]:
        if self.function is None:
            names = self.names or tuple(k for k in info if k.startswith(DEFAULT_TERM_PATTERN))
            return {k: as_number(info[k], f"`info[{k!r}]`") for k in names}
        added = self.function(obs, action, next_obs, info)
        if not isinstance(added, Mapping):
            raise ConfigError(
                f"terms function `{self.function_path}` returned {type(added).__name__}; it "
                "must return a mapping term -> number"
            )
        terms = {OWN_REWARD_TERM: reward}
        for name, value in added.items():
            if name == OWN_REWARD_TERM:
                raise ConfigError(
                    f"terms function `{self.function_path}` returned a term {name!r}: that "
                    "name is the environment's own reward; name the function's terms otherwise"
                )
            terms[str(name)] = as_number(value, f"term {name!r} of `{self.function_path}`")
        return terms


def _probe(env_cfg: Mapping[str, Any]) -> DiscoveredTerms:
    reward = env_cfg.get("reward") or {}
    names = tuple(reward["terms"]) if reward.get("terms") is not None else None
    function_path = reward.get("terms_fn")
    if names is not None and function_path is not None:
        raise ConfigError(
            "`env.reward.terms` and `env.reward.terms_fn` exclude each other: the terms come "
            "from `info` or from the function"
        )
    source = _TermSource(names, function_path)
    env = make_upstream(
        str(env_cfg["id"]), env_cfg.get("max_episode_steps"), env_cfg.get("kwargs") or {}
    )
    defaults = dict(reward.get("defaults") or {})
    base: dict[str, float] | None = None
    try:
        obs, _ = env.reset(seed=0)
        env.action_space.seed(0)
        for step in range(PROBE_STEPS):
            action = env.action_space.sample()
            next_obs, r, terminated, truncated, info = env.step(action)
            if function_path is None:
                _check_keys(names, info, env_cfg["id"])
            terms = _probe_terms(source, (obs, action, next_obs, info, float(r)), step)
            if base is None:
                base = _base_weights(terms, defaults, function_path)
            elif set(terms) != set(base):
                raise ConfigError(
                    f"the terms changed at probe step {step}: missing "
                    f"{sorted(set(base) - set(terms))}, new {sorted(set(terms) - set(base))}; "
                    "every step must report the same terms"
                    + (f" (terms function `{function_path}`)" if function_path else "")
                )
            if function_path is None:
                check_sum(terms, base, float(r), step, f"env `{env_cfg['id']}`")
            obs = next_obs
            if terminated or truncated:
                obs, _ = env.reset()
    finally:
        env.close()
    assert base is not None
    return DiscoveredTerms(base)


def _probe_terms(source: _TermSource, step_data: tuple[Any, ...], step: int) -> dict[str, float]:
    try:
        return source(*step_data)
    except ConfigError:
        raise
    except Exception as err:  # the user's function: any error is a config error, before training
        raise ConfigError(
            f"terms function `{source.function_path}` raised at probe step {step}: "
            f"{type(err).__name__}: {err}"
        ) from err


def _base_weights(
    terms: Mapping[str, float], defaults: Mapping[str, Any], function_path: str | None
) -> dict[str, float]:
    """Info terms enter the reward with weight 1 (or their `defaults`); added terms with 0."""
    if function_path is None:
        return {t: float(defaults.get(t, 1.0)) for t in terms}
    return {t: 1.0 if t == OWN_REWARD_TERM else 0.0 for t in terms}


def _check_keys(names: tuple[str, ...] | None, info: Mapping[str, Any], id_: Any) -> None:
    present = sorted(info)
    if names is None:
        if not any(k.startswith(DEFAULT_TERM_PATTERN) for k in info):
            raise ConfigError(
                f"env `{id_}` reports no reward terms: no `info` key starts with "
                f"{DEFAULT_TERM_PATTERN!r} (its keys: {present or 'none'}). List the terms "
                "(`env.reward.terms: [...]`) or give a terms function "
                "(`env.reward.terms_fn: package.module:function`)"
            )
        return
    missing = [n for n in names if n not in info]
    if missing:
        raise ConfigError(
            f"`env.reward.terms` names {missing}, which env `{id_}` does not report in "
            f"`info`; its keys: {present or 'none'}"
        )


@functools.lru_cache(maxsize=64)
def _discover_cached(key: str) -> DiscoveredTerms:
    return _probe(json.loads(key))


def discover(env_cfg: Mapping[str, Any]) -> DiscoveredTerms:
    """The environment's terms and base weights, from a seeded probe rollout (cached).

    Raises:
        ConfigError: for an unknown id, terms that match no key (naming the keys present),
            terms that do not sum to the reward (naming the residual), or a terms function
            that does not import, raises, returns a non-number or omits a term.
    """
    reward = env_cfg.get("reward") or {}
    key = {
        "id": env_cfg["id"],
        "max_episode_steps": env_cfg.get("max_episode_steps"),
        "kwargs": env_cfg.get("kwargs") or {},
        "reward": {k: reward.get(k) for k in ("terms", "terms_fn", "defaults")},
    }
    return _discover_cached(json.dumps(key, sort_keys=True, default=str))


def complete(env_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The env section with every discovered term's weight and range (`complete_reward`)."""
    return {**env_cfg, "reward": complete_reward(env_cfg.get("reward") or {}, discover(env_cfg))}


def validate(spec: EnvSpec) -> None:
    """What a generic Gymnasium env cannot take; the probe already ran in `complete`.

    Raises:
        ConfigError: for `env.options`, an unknown normalisation or task objective.
    """
    if spec.options:
        raise ConfigError(
            f"env `{spec.name}` takes no `env.options`, got {sorted(spec.options)}; the "
            "environment's own constructor arguments go in `env.kwargs`"
        )
    if spec.reward.normalization not in ("none", "l1"):
        raise ConfigError(
            f"`env.reward.normalization` is {spec.reward.normalization!r}; allowed: none, l1"
        )
    episode_measure(spec.task_objective)


def episode_measure(objective: TaskObjectiveSpec) -> Callable[[list[float], list[Any]], float]:
    """o_goal of one episode from its own (unshaped) rewards and its infos.

    Raises:
        ConfigError: for an unknown objective or aggregate, or a function that does not load.
    """
    if objective.name == "return":
        return lambda rewards, infos: float(np.sum(rewards))
    if objective.name == "info":
        if not objective.key:
            raise ConfigError("`env.task_objective.name: info` needs `env.task_objective.key`")
        if objective.aggregate not in AGGREGATES:
            raise ConfigError(
                f"`env.task_objective.aggregate` is {objective.aggregate!r}; allowed: "
                f"{', '.join(AGGREGATES)}"
            )
        return functools.partial(
            _info_measure, objective.key, AGGREGATES[objective.aggregate], objective.failure_value
        )
    if objective.name == "function":
        if not objective.function:
            raise ConfigError(
                "`env.task_objective.name: function` needs `env.task_objective.function` "
                "(package.module:function of (rewards, infos) -> number)"
            )
        function = load_function(objective.function, "env.task_objective.function")
        return lambda rewards, infos: as_number(
            function(np.asarray(rewards, dtype=np.float64), infos),
            f"`{objective.function}`'s value",
        )
    raise ConfigError(
        f"`env.task_objective.name` is {objective.name!r}; allowed for a generic env: "
        f"{', '.join(OBJECTIVES)}"
    )


def _info_measure(
    key: str,
    aggregate: Callable[[list[float]], float],
    failure_value: float | None,
    rewards: list[float],
    infos: list[Any],
) -> float:
    values = [float(info[key]) for info in infos if key in info]
    if values:
        return float(aggregate(values))
    if failure_value is None:
        raise KeyError(
            f"no step of the episode reported info[{key!r}]; set "
            "`env.task_objective.failure_value` for episodes without it"
        )
    return failure_value


class EpisodeObjective(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Reports o_goal in `info["o_goal"]` at every episode end, from the env's own rewards."""

    def __init__(
        self, env: gym.Env[Any, Any], measure: Callable[[list[float], list[Any]], float]
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        self._measure = measure
        self._rewards: list[float] = []
        self._infos: list[Any] = []

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Start a new episode."""
        self._rewards, self._infos = [], []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step; at the episode's end, report o_goal."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._rewards.append(float(reward))
        self._infos.append(info)
        if terminated or truncated:
            info = {**info, O_GOAL_INFO_KEY: self._measure(self._rewards, self._infos)}
        return obs, reward, terminated, truncated, info


class ShapedTerms(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """The reward re-weighted term by term (`shaped_reward`): the own reward at base weights."""

    def __init__(
        self,
        env: gym.Env[Any, Any],
        source: _TermSource,
        weights: Mapping[str, float],
        base: Mapping[str, float],
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, weights=dict(weights))
        gym.Wrapper.__init__(self, env)
        self._source = source
        self._weights = dict(weights)
        self._base = dict(base)
        self._exact = all(self._weights[t] == self._base[t] for t in self._weights)
        self._obs: Any = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset and keep the observation (a terms function sees it)."""
        self._obs, info = self.env.reset(**kwargs)
        return self._obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step upstream; re-weight its reward from this step's terms."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if not self._exact:
            terms = self._source(self._obs, action, obs, info, float(reward))
            reward = shaped_reward(float(reward), terms, self._weights, self._base)
        self._obs = obs
        return obs, reward, terminated, truncated, info


def make_gymnasium(spec: EnvSpec, weights: Mapping[str, float] | None) -> gym.Env[Any, Any]:
    """The env of `spec.id` with its terms re-weighted (None: the default weights)."""
    env: gym.Env[Any, Any] = make_upstream(spec.id, spec.max_episode_steps, spec.kwargs)
    env = EpisodeObjective(env, episode_measure(spec.task_objective))
    reward = spec.reward
    source = _TermSource(reward.terms, reward.terms_fn)
    return ShapedTerms(
        env, source, reward.defaults if weights is None else weights, reward.base_weights
    )


def reward_facts(spec: EnvSpec) -> dict[str, Any]:
    """The discovered terms and the weights actually used, for the record."""
    return {
        "terms": list(spec.reward.base_weights),
        "base_weights": dict(spec.reward.base_weights),
        "default_weights": dict(spec.reward.defaults),
        "effective_weights": dict(spec.reward.effective_weights),
    }
