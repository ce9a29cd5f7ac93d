"""The generic sweeper's inputs, derived from the RL config (resolvers `hpo_rs.max_steps`, ...).

The sweeper knows no RL: it gets a fidelity range, a rollout quantum and a search space.
These derive them from the env, algo, budget and search groups, with the same functions the
run spec uses, so the two can never disagree. `search`, `search_space` and `sweep_budget`
(the sweep's seeds and brackets at the chosen budget) are this layer's top-level keys: a
training ignores them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

from omegaconf import DictConfig, OmegaConf

from hpo_rs.budget import resolve_step_scale
from hpo_rs.hyperparameters import SHAPE_HYPERPARAMETERS, scaled_steps
from hpo_rs.hyperparameters import rollout_quantum as spec_rollout_quantum

KEYS = frozenset({"search", "search_space", "sweep_budget"})  # top-level keys of this layer

SEARCH_MODES = ("search", "random", "fixed")


def max_steps(*, _root_: DictConfig) -> int:
    """The full budget of (env, algo) at the chosen budget: the sweeper's maximum fidelity."""
    scale = resolve_step_scale(
        _root_.budget.step_scale, _root_.env.name, _root_.algo.name, _root_.budget.name
    )
    return scaled_steps(int(_root_.algo.training_steps), scale)


def _sweep_budget(root: DictConfig, key: str) -> Any:
    sweep_budget = root.get("sweep_budget")
    if sweep_budget is None or key not in sweep_budget:
        raise ValueError(
            f"no sweep budget for `budget={root.budget.name}`: add "
            f"conf/sweep_budget/{root.budget.name}.yaml with `seeds` (training seeds per "
            "configuration) and `brackets` (per algorithm), or set "
            "`hydra.sweeper.seeds.values` and `hydra.sweeper.limits.brackets`"
        )
    return sweep_budget[key]


def sweep_seeds(*, _root_: DictConfig) -> list[int]:
    """`hydra.sweeper.seeds.values`: the training seeds of each configuration at this budget."""
    return [int(s) for s in _sweep_budget(_root_, "seeds")]


def sweep_brackets(*, _root_: DictConfig) -> int:
    """`hydra.sweeper.limits.brackets`: the DEHB brackets of this algorithm at this budget."""
    brackets = _sweep_budget(_root_, "brackets")
    algo = _root_.algo.name
    if algo not in brackets:
        raise ValueError(
            f"`sweep_budget.brackets` of budget `{_root_.budget.name}` has no entry for "
            f"`{algo}` (has: {', '.join(map(str, brackets))})"
        )
    return int(brackets[algo])


def rollout_quantum(*, _root_: DictConfig) -> int:
    """Env steps the algorithm trains in one indivisible unit (`hpo_rs.spec.rollout_quantum`)."""
    return spec_rollout_quantum(_root_.algo)


def _render(name: str, spec: Any, algo: DictConfig) -> Any:
    if isinstance(spec, Mapping) and "relative_choice" in spec:  # {b/2, b, 2b} of the baseline's b
        base = algo[name]
        return {"type": "categorical", "choices": [int(base * f) for f in spec["relative_choice"]]}
    return spec


def search_params(*, _root_: DictConfig) -> dict[str, Any]:
    """`hydra.sweeper.params`: algo hyperparameters and/or env reward weights, as `search` says.

    What is derived here (weight ranges, the batch sizes around the baseline's) goes to the
    sweeper as structured entries, never as sweep strings for it to parse back; the search
    space files keep Hydra's sweep grammar, which users write.
    """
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
    for key, (low, high) in _reward_split(_root_)[0].items():
        params[key] = {"type": "float", "lower": float(low), "upper": float(high)}
    return params


def pack_static(*, _root_: DictConfig) -> list[str]:
    """`hydra.sweeper.pack.static`: the searched hyperparameters that change a program's shapes.

    A packed job then holds trials that one vmapped program can train together.
    """
    searched = search_params(_root_=_root_)
    return sorted(k for k in searched if k.partition(".")[2] in SHAPE_HYPERPARAMETERS)


SCALE_KEY = "env.reward.scale"  # alpha, where it has a range (Brax SAC, explicit scaling)
ALPHA_MODES = ("drawn", "searched")


Ranges = dict[str, tuple[float, float]]


def _reward_split(root: DictConfig) -> tuple[Ranges, Ranges]:
    """The reward parameters DEHB searches, and those drawn per configuration (DEHB/RS).

    `search.reward`: search (all searched), random (all drawn; alpha searched instead where
    `search.alpha` is `searched` and hyperparameters are searched too), fixed (none).
    """
    search = root.search
    if search.reward not in ("search", "random"):
        return {}, {}
    ranges = reward_ranges(root.env)
    if search.reward == "search":
        return ranges, {}
    mode = search.get("alpha", "drawn")
    if mode not in ALPHA_MODES:
        raise ValueError(f"`search.alpha` is {mode!r}; allowed: {', '.join(ALPHA_MODES)}")
    if mode == "searched" and search.hyperparameters and SCALE_KEY in ranges:
        return {SCALE_KEY: ranges.pop(SCALE_KEY)}, ranges
    return {}, ranges


def reward_ranges(env: DictConfig) -> Ranges:
    """The searched reward parameters: every weight, and alpha where it has a range.

    A generic env's terms are discovered by its adapter (`hpo_rs.envs.complete_env`); a
    weight the config does not name is added to it (Hydra's `++`), so the trials' overrides
    need no key the env's file could not know.
    """
    from hpo_rs.envs import complete_env  # imports the env libraries: only for a reward search

    written = cast(dict[str, Any], OmegaConf.to_container(env, resolve=True))
    reward = complete_env(written)["reward"]
    named = set((written.get("reward") or {}).get("weights") or {})
    ranges = {
        f"{'' if t in named else '++'}env.reward.weights.{t}": (float(lo), float(hi))
        for t, (lo, hi) in reward["ranges"].items()
    }
    if reward.get("scale_range") is not None:
        low, high = reward["scale_range"]
        ranges[SCALE_KEY] = (float(low), float(high))
    return ranges


def random_weights(*, _root_: DictConfig) -> dict[str, list[float]]:
    """`hydra.sweeper.random_weights`: reward parameters drawn per configuration (DEHB/RS)."""
    return {k: list(bounds) for k, bounds in _reward_split(_root_)[1].items()}
