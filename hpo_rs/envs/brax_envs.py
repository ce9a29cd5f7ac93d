"""Brax Ant and Humanoid on upstream `brax.envs`, with the reward recomposed from its own terms.

Brax logs every reward term in `state.metrics`. We build the upstream env with unit term
weights, so each logged term is its raw value (forward velocity, 1 while alive, minus the
squared action), and the reward becomes `alpha * sum_k w_k * term_k`. At the upstream weights
this is the upstream reward (a test checks it on a jitted rollout). Nothing of Brax is copied.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hpo_rs.spec import EnvSpec
from hpo_rs.typed import ConfigError

BACKENDS = ("generalized", "spring", "positional", "mjx")
"""Brax physics pipelines; the paper used `generalized`."""

NORMALIZATIONS = ("none", "l1")

OPTION_KEYS = ("backend", "unit_weights", "terms", "o_goal_metric")
"""`env.options`: the backend; the constructor arguments that make every logged term raw; the
`state.metrics` key of each reward term; the metric whose episode sum is o_goal."""


def _options(spec: EnvSpec) -> dict[str, Any]:
    unknown = sorted(set(spec.options) - set(OPTION_KEYS))
    missing = sorted(set(OPTION_KEYS) - set(spec.options))
    if unknown or missing:
        raise ConfigError(
            f"`env.options` of Brax env `{spec.name}`: unknown {unknown}, missing {missing}; "
            f"the keys are {', '.join(OPTION_KEYS)}"
        )
    return dict(spec.options)


def validate(spec: EnvSpec) -> None:
    """Brax-specific checks, before anything is compiled.

    Raises:
        ConfigError: for an unknown backend or normalisation, or terms that do not match the
            weights.
    """
    options = _options(spec)
    if options["backend"] not in BACKENDS:
        raise ConfigError(
            f"`env.options.backend` is {options['backend']!r}; allowed: {', '.join(BACKENDS)}"
        )
    if spec.reward.normalization not in NORMALIZATIONS:
        raise ConfigError(
            f"`env.reward.normalization` is {spec.reward.normalization!r} for Brax env "
            f"`{spec.name}`; allowed: {', '.join(NORMALIZATIONS)}"
        )
    if set(options["terms"]) != set(spec.reward.weights):
        raise ConfigError(
            f"`env.options.terms` ({sorted(options['terms'])}) must name a metric for every "
            f"reward weight ({sorted(spec.reward.weights)})"
        )


def reward_facts(spec: EnvSpec) -> dict[str, Any]:
    """The derived reward for the record: the weights actually used (after normalisation)."""
    return {"effective_weights": dict(spec.reward.effective_weights)}


def make_brax_env(spec: EnvSpec, weights: Mapping[str, float] | None) -> Any:
    """The upstream Brax env (`weights` None: its own reward) or our re-weighted one.

    alpha is applied by `hpo_rs.envs.make_env` (`scale_reward`), as for every env: Brax's
    trainers get reward scaling 1, so alpha means the same for PPO and SAC.
    """
    from brax import envs

    from hpo_rs.envs.brax_reward import ReweightedReward  # imports Brax: only when needed

    options = _options(spec)
    backend = options["backend"]
    if weights is None:
        return envs.get_environment(spec.id, backend=backend)
    raw = envs.get_environment(spec.id, backend=backend, **dict(options["unit_weights"]))
    return ReweightedReward(raw, dict(options["terms"]), dict(weights))


def scale_reward(env: Any, scale: float) -> Any:
    """The Brax env with its reward times `scale` (a Brax wrapper, traced into the jit)."""
    from hpo_rs.envs.brax_reward import ScaledReward

    return ScaledReward(env, scale)
