"""OmegaConf resolvers that turn the RL config into the generic sweeper's inputs.

The sweeper knows no RL: it gets a fidelity range, a rollout quantum and a search space.
These resolvers derive them from the env, algo, budget and search groups, with the same
functions the run spec uses, so the two can never disagree. Registered on import of
`hpo_rs.run` (before Hydra composes anything).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from typing import Any, cast

import numpy as np
from omegaconf import DictConfig, OmegaConf

from hpo_rs.spec import most_specific, resolve_step_scale, scaled_steps
from hpo_rs.spec import rollout_quantum as spec_rollout_quantum

SEARCH_MODES = ("search", "random", "fixed")


def max_steps(*, _root_: DictConfig) -> int:
    """The full budget of (env, algo) at the chosen budget: the sweeper's maximum fidelity."""
    scale = resolve_step_scale(
        _root_.budget.step_scale, _root_.env.name, _root_.algo.name, _root_.budget.name
    )
    return scaled_steps(int(_root_.algo.training_steps), scale)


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


def job_minutes(*, _root_: DictConfig) -> int:
    """A cluster job's time limit: start-up plus the expected training time, with a margin.

    The job's longest training is the sweep's full budget, times the seeds it trains in one
    job when `hydra.sweeper.seeds.mode` is `all`.
    """
    resources = _root_.job_resources
    env, algo = str(_root_.env.name), str(_root_.algo.name)
    _, steps_per_s = most_specific(resources.steps_per_s, "job_resources.steps_per_s", env, algo)
    trainings = 1
    if OmegaConf.select(_root_, "hydra.sweeper.seeds.mode", default="per_seed") == "all":
        trainings = len(OmegaConf.select(_root_, "hydra.sweeper.seeds.values", default=[0]))
    seconds = float(resources.safety_factor) * trainings * max_steps(_root_=_root_)
    seconds /= float(steps_per_s)
    return math.ceil(float(resources.startup_min) + seconds / 60)


def job_cpus(*, _root_: DictConfig) -> int:
    """CPUs of a cluster job for (env, algo): env processes, learner, compilation."""
    env, algo = str(_root_.env.name), str(_root_.algo.name)
    return int(most_specific(_root_.job_resources.cpus, "job_resources.cpus", env, algo)[1])


GRID_SPACINGS = ("linear", "geometric")


def grid(low: float, high: float, points: int, spacing: str) -> list[float]:
    """An axis of a landscape grid: `points` values from low to high, linear or geometric."""
    if spacing not in GRID_SPACINGS:
        raise ValueError(f"grid spacing {spacing!r}; allowed: {', '.join(GRID_SPACINGS)}")
    if points < 1:
        raise ValueError(f"`landscape.points` is {points}; it must be at least 1")
    spaced = np.linspace if spacing == "linear" else np.geomspace
    values = spaced(low, high, points)
    return [float(v) for v in values]


def landscape_axis(name: str, *, _root_: DictConfig) -> str:
    """One axis of the landscape grid in the basic sweeper's grammar (`a,b,c`), or its seeds.

    The experiment file names the config key of each axis; `landscape.axes.<name>` its range
    and spacing, `landscape.points` the grid size (conf/landscape/default.yaml).
    """
    landscape = _root_.landscape
    if name == "seeds":
        return ",".join(str(int(s)) for s in landscape.seeds)
    if name not in landscape.axes:
        raise ValueError(
            f"no landscape axis {name!r}; allowed: {', '.join(map(str, landscape.axes))}"
        )
    for role in ("hyperparameter", "weight"):
        if str(landscape[role]) not in landscape.axes:
            raise ValueError(
                f"`landscape.{role}` is {landscape[role]!r}; allowed: "
                f"{', '.join(map(str, landscape.axes))}"
            )
    axis = landscape.axes[name]
    values = grid(float(axis.low), float(axis.high), int(landscape.points), str(axis.spacing))
    return ",".join(repr(v) for v in values)


def env_name(env_id: str) -> str:
    """A generic env's name from its id: lower case, `_` for anything but letters and digits.

    `Hopper-v5` -> `hopper_v5`: a folder name and a key of the per-(env, algo) mappings
    (`budget.step_scale`, `job_resources`) that Hydra's override grammar accepts.
    """
    return re.sub(r"[^0-9a-z]+", "_", env_id.lower()).strip("_")


def register() -> None:
    """Register the resolvers once (idempotent)."""
    for name, fn in (
        ("hpo_rs.max_steps", max_steps),
        ("hpo_rs.rollout_quantum", rollout_quantum),
        ("hpo_rs.search_params", search_params),
        ("hpo_rs.random_weights", random_weights),
        ("hpo_rs.job_minutes", job_minutes),
        ("hpo_rs.job_cpus", job_cpus),
        ("hpo_rs.landscape_axis", landscape_axis),
        ("hpo_rs.cpu_count", lambda: os.cpu_count() or 1),
        ("hpo_rs.env_name", env_name),
    ):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)
