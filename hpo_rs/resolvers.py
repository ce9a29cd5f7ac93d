"""OmegaConf resolvers that turn the RL config into the generic sweeper's inputs.

The sweeper knows no RL: it gets a fidelity range, a rollout quantum and a search space.
These resolvers derive them from the env, algo, budget and search groups, with the same
functions the run spec uses, so the two can never disagree. Registered on import of
`hpo_rs.run` (before Hydra composes anything).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from omegaconf import DictConfig, OmegaConf

from hpo_rs.spec import resolve_step_scale, scaled_steps

SEARCH_MODES = ("search", "random", "fixed")


def max_steps(*, _root_: DictConfig) -> int:
    """The full budget of (env, algo) at the chosen budget: the sweeper's maximum fidelity."""
    scale = resolve_step_scale(
        _root_.budget.step_scale, _root_.env.name, _root_.algo.name, _root_.budget.name
    )
    return scaled_steps(int(_root_.algo.training_steps), scale)


def rollout_quantum(*, _root_: DictConfig) -> int:
    """Env steps the algorithm trains in one indivisible unit.

    SBX PPO: n_steps * n_envs; Brax PPO: batch_size * n_minibatches * n_steps; SAC: n_envs.
    """
    algo = _root_.algo
    if algo.get("n_minibatches") is not None:
        return int(algo.batch_size) * int(algo.n_minibatches) * int(algo.n_steps)
    return int(algo.get("n_steps", 1)) * int(algo.n_envs)


def _render(name: str, spec: Any, algo: DictConfig) -> Any:
    if isinstance(spec, Mapping) and "relative_choice" in spec:  # {b/2, b, 2b} of the baseline's b
        base = algo[name]
        return "choice(" + ", ".join(str(int(base * f)) for f in spec["relative_choice"]) + ")"
    return spec


def search_params(*, _root_: DictConfig) -> dict[str, Any]:
    """`hydra.sweeper.params`: algo hyperparameters and/or env reward weights, as `search` says."""
    search = _root_.search
    if search.reward not in SEARCH_MODES:
        raise ValueError(
            f"`search.reward` is {search.reward!r}; allowed: {', '.join(SEARCH_MODES)}"
        )
    params: dict[str, Any] = {}
    if search.hyperparameters:
        space = OmegaConf.to_container(_root_.search_space.hpo, resolve=True)
        assert isinstance(space, dict)
        params.update({f"algo.{k!s}": _render(str(k), v, _root_.algo) for k, v in space.items()})
    if search.reward == "search":
        for key, (low, high) in reward_ranges(_root_.env.reward).items():
            params[key] = f"interval({low}, {high})"
    return params


def reward_ranges(reward: DictConfig) -> dict[str, tuple[float, float]]:
    """The searched reward parameters: every weight, and alpha where it has a range."""
    ranges = {
        f"env.reward.weights.{t}": (float(lo), float(hi)) for t, (lo, hi) in reward.ranges.items()
    }
    if reward.get("scale_range") is not None:
        low, high = reward.scale_range
        ranges["env.reward.scale"] = (float(low), float(high))
    return ranges


def random_weights(*, _root_: DictConfig) -> dict[str, list[float]]:
    """`hydra.sweeper.random_weights`: reward parameters drawn per configuration (DEHB/RS)."""
    if _root_.search.reward != "random":
        return {}
    return {k: list(bounds) for k, bounds in reward_ranges(_root_.env.reward).items()}


def register() -> None:
    """Register the resolvers once (idempotent)."""
    for name, fn in (
        ("hpo_rs.max_steps", max_steps),
        ("hpo_rs.rollout_quantum", rollout_quantum),
        ("hpo_rs.search_params", search_params),
        ("hpo_rs.random_weights", random_weights),
    ):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)
