"""Typed, frozen run specification built once from the composed Hydra config.

The hyperparameters' types and checks live in `hpo_rs.hyperparameters`, the budget group's in
`hpo_rs.budget`; both are re-exported here, the one place a run spec is read from.

The config is never mutated: every derived value (gamma from 1-gamma, step counts scaled by the
budget, evaluation reset seeds) is computed here into a separate `RunSpec`, and both are logged.
The generic validation happens here; what one environment or trainer family cannot do is
checked by its registry entry (`hpo_rs.envs.registry`, `hpo_rs.algos.registry`), and
`hpo_rs.run.prepare` runs both before anything is built. Every error names the offending key
and the allowed values (the conversion of a config section and the errors: `hpo_rs.typed`).
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from hpo_rs.budget import BudgetConfig as BudgetConfig
from hpo_rs.budget import most_specific as most_specific
from hpo_rs.budget import resolve_episodes as resolve_episodes
from hpo_rs.budget import resolve_step_scale as resolve_step_scale
from hpo_rs.hyperparameters import HYPERPARAMETER_TYPES as HYPERPARAMETER_TYPES
from hpo_rs.hyperparameters import Hyperparameters as Hyperparameters
from hpo_rs.hyperparameters import PpoHyperparameters as PpoHyperparameters
from hpo_rs.hyperparameters import SacHyperparameters as SacHyperparameters
from hpo_rs.hyperparameters import VecEnvKind as VecEnvKind
from hpo_rs.hyperparameters import gamma_from_one_minus as gamma_from_one_minus
from hpo_rs.hyperparameters import one_minus_from_gamma as one_minus_from_gamma
from hpo_rs.hyperparameters import rollout_quantum as rollout_quantum
from hpo_rs.hyperparameters import scale_hyperparameters as scale_hyperparameters
from hpo_rs.hyperparameters import scaled_steps as scaled_steps
from hpo_rs.hyperparameters import validate_hyperparameters
from hpo_rs.objectives import Direction
from hpo_rs.typed import ConfigError, InfeasibleConfig, coerce, from_mapping, require


@dataclass(frozen=True)
class RewardSpec:
    """Reward shaping: weights per term, their allowed ranges and the reward scale alpha."""

    weights: Mapping[str, float]
    ranges: Mapping[str, tuple[float, ...]]
    scale: float = 1.0  # alpha; multiplies the whole shaped reward
    scale_range: tuple[float, ...] | None = None  # alpha's search range; None: not searched
    # none | l1 (weights rescaled to `l1_norm`, the default weights' L1 norm) | env-specific
    # (robosuite); each env says which it allows
    normalization: str = "none"
    l1_norm: float | None = None
    scaling: str | None = None  # explicit | implicit where the study compared both (Brax SAC)
    # Generic envs (`hpo_rs.envs.reward_terms`): where the terms come from, and the weights
    # with which they sum to the env's own reward (base) and the default-shaped reward's.
    terms: tuple[str, ...] | None = None  # None: discovered (`info` / metrics keys `reward_*`)
    terms_fn: str | None = None  # package.module:function adding terms beside the own reward
    defaults: Mapping[str, float] = field(default_factory=dict)
    base_weights: Mapping[str, float] = field(default_factory=dict)

    @property
    def effective_weights(self) -> Mapping[str, float]:
        """The weights the reward uses: as configured, or rescaled to `l1_norm` (explicit).

        A derived value: the configured weights are never overwritten. `build_run_spec`
        refuses all-zero weights under `l1` before this is ever computed.
        """
        if self.normalization != "l1":
            return self.weights
        assert self.l1_norm is not None
        total = sum(abs(w) for w in self.weights.values())
        return types.MappingProxyType(
            {k: self.l1_norm * w / total for k, w in self.weights.items()}
        )


@dataclass(frozen=True)
class TaskObjectiveSpec:
    """The environment's sparse task objective o_goal and its direction."""

    name: str
    direction: Direction
    time_limit: int = 1000  # LunarLander: landing time of an episode that never came to rest
    # Generic envs: `return` (the own, unshaped return), `info` (an info key's aggregate over
    # the episode) or `function` (package.module:function of (rewards, infos) -> number).
    key: str | None = None
    aggregate: str = "last"  # last | sum | mean | max | min
    function: str | None = None
    failure_value: float | None = None  # o_goal of an episode that never reported `key`


@dataclass(frozen=True)
class EnvSpec:
    """One environment, with its reward shape and task objective."""

    name: str
    trainer: str  # trainer adapter family: sbx | brax
    id: str  # upstream id (Gymnasium id, Brax env name, robosuite env name)
    max_episode_steps: int | None  # None: the Gymnasium registration's own limit
    reward: RewardSpec
    task_objective: TaskObjectiveSpec
    options: Mapping[str, Any] = field(default_factory=dict)  # env-specific; the env validates
    adapter: str | None = None  # `hpo_rs.envs.registry.ENVS` key; None: `name`
    kwargs: Mapping[str, Any] = field(default_factory=dict)  # the upstream constructor's own
    evaluation_envs: int = 32  # parallel evaluation envs unless `evaluation.n_envs` says

    @property
    def episode_steps(self) -> int:
        """The episode length, for an env that needs one (Brax, robosuite, LunarLander).

        Raises:
            ConfigError: where `env.max_episode_steps` is null.
        """
        if self.max_episode_steps is None:
            raise ConfigError(f"env `{self.name}` needs `env.max_episode_steps` (an integer)")
        return self.max_episode_steps


@dataclass(frozen=True)
class AlgoSpec:
    """Algorithm name plus its typed hyperparameters (with derived values as properties)."""

    name: str
    hyperparameters: Hyperparameters

    @property
    def gamma(self) -> float:
        """Discount derived from the searched 1-gamma."""
        return gamma_from_one_minus(self.hyperparameters.one_minus_gamma)


@dataclass(frozen=True)
class ObjectiveSpec:
    """Scalarisation of o_goal over evaluation episodes: single (mean) or multi (mean and std)."""

    name: str
    mean_weight: float = 1.0
    std_weight: float = 0.0


@dataclass(frozen=True)
class EvaluationSpec:
    """Periodic and final evaluation of the policy on the canonical environment."""

    every_steps: int
    n_episodes: int
    final_n_episodes: int
    select: Literal["best", "last"] = "best"
    # what the sweeper is told: the selected checkpoint re-evaluated on fresh episodes, or its
    # periodic evaluation (the study's code: the best periodic value)
    fitness: Literal["reevaluated", "best_periodic"] = "reevaluated"
    n_envs: int = 32  # parallel evaluation envs; inference is batched over them
    eval_seeds: tuple[int, ...] = ()  # reset seeds of the periodic evaluations
    final_seeds: tuple[int, ...] = ()  # fresh reset seeds for re-evaluating the selection


@dataclass(frozen=True)
class EvaluationConfig:
    """The `evaluation` config section as written."""

    select: Literal["best", "last"] = "best"
    fitness: Literal["reevaluated", "best_periodic"] = "reevaluated"
    n_envs: int | None = None  # None: the env's `evaluation_envs`


@dataclass(frozen=True)
class RunSpec:
    """Everything one training job needs, typed, validated and frozen."""

    env: EnvSpec
    algo: AlgoSpec
    objective: ObjectiveSpec
    evaluation: EvaluationSpec
    budget_name: str
    budget_steps: int  # the fidelity: training env steps of this run
    max_budget_steps: int  # the budget's maximum (full-budget) steps
    step_scale: float  # budget scale applied to the baseline's step counts
    seed: int
    protocol: str  # as_printed | as_run (conf/protocol)


# --------------------------------------------------------------------------------------------
# Validation and derivation
# --------------------------------------------------------------------------------------------


def _validate_reward(reward: RewardSpec, env: str) -> None:
    allowed = sorted(reward.ranges)
    unknown = sorted(set(reward.weights) - set(reward.ranges))
    require(
        not unknown,
        f"unknown reward term(s) {unknown} for env `{env}`; allowed terms: {', '.join(allowed)}",
    )
    for term, bounds in reward.ranges.items():
        require(term in reward.weights, f"missing reward weight `env.reward.weights.{term}`")
        require(
            len(bounds) == 2 and bounds[0] <= bounds[1],
            f"`env.reward.ranges.{term}` is {list(bounds)}; it must be [low, high] with "
            "low <= high",
        )
        low, high = bounds
        value = reward.weights[term]
        require(
            low <= value <= high,
            f"`env.reward.weights.{term}` ({value}) lies outside its range [{low}, {high}]",
        )
    if reward.scale_range is None:
        require(reward.scale > 0, f"`env.reward.scale` ({reward.scale}) must be > 0")
    else:
        low, high = reward.scale_range
        require(
            low <= reward.scale <= high,
            f"`env.reward.scale` ({reward.scale}) lies outside `env.reward.scale_range` "
            f"[{low}, {high}]",
        )
    if reward.normalization == "l1":
        require(
            reward.l1_norm is not None and reward.l1_norm > 0,
            "`env.reward.normalization: l1` needs `env.reward.l1_norm` > 0 (the default "
            "weights' L1 norm)",
        )
        if not any(reward.weights.values()):
            raise InfeasibleConfig(
                f"all reward weights of env `{env}` are 0: `env.reward.normalization: l1` "
                "cannot rescale them to the default L1 norm"
            )


def derive_seeds(seed: int, purpose: int, n: int) -> tuple[int, ...]:
    """`n` reset seeds derived from the training seed; `purpose` separates independent streams."""
    import numpy as np

    state = np.random.SeedSequence([seed, purpose]).generate_state(n, dtype=np.uint32)
    return tuple(int(s) for s in state)


EVAL_SEED_STREAM = 1  # periodic evaluations: the same episodes for every checkpoint
FINAL_SEED_STREAM = 2  # re-evaluation of the selected checkpoint: fresh episodes


# The top-level keys of the task: what decides a trained value. The others belong to execution
# (`hpo_rs.execution`) and to the layers around a training (`hpo_rs.resolvers.LAYER_KEYS`);
# `hpo_rs.run.prepare` refuses a key none of them owns.
TASK_KEYS = frozenset(
    {
        "env",
        "algo",
        "protocol",  # as_printed | as_run: its options are set in the groups it names
        "objective",
        "budget",
        "evaluation",
        "seed",
        "budget_steps",
        "scaling",  # which reward scaling was asked for; checked against env.reward.scaling
    }
)


def build_run_spec(cfg: Mapping[str, Any]) -> RunSpec:
    """Validate the resolved config (a plain mapping) and derive the frozen run spec.

    Reads the `TASK_KEYS` alone; the others are checked by their own layers.

    Args:
        cfg: `OmegaConf.to_container(cfg, resolve=True)` of the composed config.

    Raises:
        ConfigError: for any invalid value, naming the key and the allowed values.
    """
    env_cfg = dict(cfg["env"])
    env = from_mapping(EnvSpec, env_cfg, "env")
    require(
        env.max_episode_steps is None or env.max_episode_steps >= 1,
        "`env.max_episode_steps` must be >= 1 (or null: the registration's own limit)",
    )
    _validate_reward(env.reward, env.name)
    asked = cfg.get("scaling", {}).get("name", "explicit")
    require(
        env.reward.scaling == asked or (env.reward.scaling is None and asked == "explicit"),
        f"`scaling={asked}` does not apply to env `{env.name}` with this algorithm: the study "
        "compared reward scalings for SAC on Brax (env=ant|humanoid algo=sac) only",
    )

    algo_cfg = dict(cfg["algo"])
    algo_name = algo_cfg.pop("name", None)
    require(
        algo_name in HYPERPARAMETER_TYPES,
        f"`algo.name` is {algo_name!r}; allowed: {', '.join(HYPERPARAMETER_TYPES)}",
    )
    hp = from_mapping(HYPERPARAMETER_TYPES[algo_name], algo_cfg, "algo")
    validate_hyperparameters(hp)

    budget = from_mapping(BudgetConfig, cfg["budget"], "budget")
    scale = resolve_step_scale(budget.step_scale, env.name, algo_name, budget.name)
    hp = scale_hyperparameters(hp, scale)
    max_steps = hp.training_steps

    raw_steps = cfg.get("budget_steps")
    budget_steps = max_steps if raw_steps is None else coerce(raw_steps, int, "budget_steps")
    require(
        1 <= budget_steps <= max_steps,
        f"`budget_steps` ({budget_steps}) must be in [1, {max_steps}] "
        f"(the `{budget.name}` budget's maximum)",
    )
    require(
        budget_steps >= hp.eval_every_steps,
        f"`budget_steps` ({budget_steps}) is below one evaluation interval "
        f"`algo.eval_every_steps` ({hp.eval_every_steps} at the `{budget.name}` budget)",
    )
    eval_episodes = resolve_episodes(
        budget.eval_episodes, "budget.eval_episodes", env.name, algo_name
    )
    final_episodes = resolve_episodes(
        budget.final_eval_episodes, "budget.final_eval_episodes", env.name, algo_name
    )

    objective = from_mapping(ObjectiveSpec, cfg["objective"], "objective")
    require(objective.mean_weight > 0, "`objective.mean_weight` must be > 0")
    require(objective.std_weight >= 0, "`objective.std_weight` must be >= 0")

    eval_cfg = from_mapping(EvaluationConfig, cfg.get("evaluation", {}), "evaluation")
    n_eval_envs = env.evaluation_envs if eval_cfg.n_envs is None else eval_cfg.n_envs
    require(n_eval_envs >= 1, f"`evaluation.n_envs` ({n_eval_envs}) must be >= 1")
    seed = coerce(cfg["seed"], int, "seed")
    require(seed >= 0, f"`seed` ({seed}) must be >= 0")
    evaluation = EvaluationSpec(
        every_steps=hp.eval_every_steps,
        n_episodes=eval_episodes,
        final_n_episodes=final_episodes,
        select=eval_cfg.select,
        fitness=eval_cfg.fitness,
        n_envs=n_eval_envs,
        eval_seeds=derive_seeds(seed, EVAL_SEED_STREAM, eval_episodes),
        final_seeds=derive_seeds(seed, FINAL_SEED_STREAM, final_episodes),
    )
    protocol = cfg["protocol"]["name"] if isinstance(cfg.get("protocol"), Mapping) else "as_printed"
    return RunSpec(
        env=env,
        algo=AlgoSpec(name=algo_name, hyperparameters=hp),
        objective=objective,
        evaluation=evaluation,
        budget_name=budget.name,
        budget_steps=budget_steps,
        max_budget_steps=max_steps,
        step_scale=scale,
        seed=seed,
        protocol=str(protocol),
    )
