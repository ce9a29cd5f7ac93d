"""The algorithms' typed hyperparameters: fields, the discount convention, checks, budget scaling.

PPO's and SAC's fields, whatever the trainer family (SBX or Brax, `hpo_rs.algos`); what one
family cannot do is checked by its registry entry.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from hpo_rs.typed import require

VecEnvKind = Literal["dummy", "subproc"]

# --------------------------------------------------------------------------------------------
# The discount convention: searched and stored as 1 - gamma.
# --------------------------------------------------------------------------------------------


def gamma_from_one_minus(one_minus_gamma: float) -> float:
    """Discount factor from its complement; the search space holds 1-gamma on a log scale.

    Raises:
        ConfigError: unless 0 < 1-gamma < 1.
    """
    require(
        0.0 < one_minus_gamma < 1.0,
        f"`algo.one_minus_gamma` ({one_minus_gamma}) must lie in (0, 1); gamma = 1 - it",
    )
    return 1.0 - one_minus_gamma


def one_minus_from_gamma(gamma: float) -> float:
    """Inverse of `gamma_from_one_minus`, for presets written with gamma itself."""
    return 1.0 - gamma


SHAPE_HYPERPARAMETERS = frozenset(
    {
        "n_envs",
        "n_steps",
        "n_epochs",
        "batch_size",
        "net_arch",
        "buffer_size",
        "gradient_steps",
        "learning_starts",
        "normalize_observations",
    }
)
"""The hyperparameters that change a compiled training's shapes or loop lengths: trainings
that differ in them cannot share one vmapped program (a packed sweep's `pack.static`)."""


@dataclass(frozen=True)
class PpoHyperparameters:
    """PPO as searched by the study (protocol.md section 3); names are SB3's."""

    learning_rate: float
    one_minus_gamma: float
    gae_lambda: float
    clip_range: float
    ent_coef: float
    vf_coef: float
    batch_size: int
    n_steps: int
    n_epochs: int
    n_envs: int = 1
    max_grad_norm: float | None = 0.5  # None: no clipping (Brax only)
    normalize_advantage: bool = True
    net_arch: tuple[int, ...] = (64, 64)
    training_steps: int = 1_000_000  # the baseline's (= paper budget's maximum) steps
    eval_every_steps: int = 80_000
    vec_env: VecEnvKind = "dummy"
    n_minibatches: int | None = None  # Brax: minibatches per update (SB3 derives them)
    normalize_observations: bool = False  # Brax: running observation normalisation

    @property
    def rollout_steps(self) -> int:
        """Env steps per PPO rollout: the granularity at which PPO can stop (`rollout_quantum`)."""
        return rollout_quantum(dataclasses.asdict(self))


@dataclass(frozen=True)
class SacHyperparameters:
    """SAC as searched by the study (protocol.md section 3); names are SB3's."""

    learning_rate: float
    one_minus_gamma: float
    tau: float
    batch_size: int
    n_envs: int = 1
    train_freq: int = 1
    gradient_steps: int = 1
    learning_starts: int = 10_000
    buffer_size: int = 1_000_000
    ent_coef: str = "auto"
    net_arch: tuple[int, ...] = (256, 256)
    training_steps: int = 500_000
    eval_every_steps: int = 25_000
    vec_env: VecEnvKind = "dummy"
    normalize_observations: bool = False  # Brax: running observation normalisation

    @property
    def rollout_steps(self) -> int:
        """Env steps per collection (`train_freq` steps of every env; `rollout_quantum`)."""
        return rollout_quantum(dataclasses.asdict(self))


def rollout_quantum(hyperparameters: Mapping[str, Any]) -> int:
    """Env steps an algorithm trains in one indivisible unit: the one definition.

    The run spec's `rollout_steps` and the sweeper's fidelity quantum (`hpo_rs.sweep_inputs`)
    both call it, on the typed fields or the raw `algo` config. SBX PPO: `n_steps * n_envs`
    (a rollout); Brax PPO (it has `n_minibatches`): `batch_size * n_minibatches * n_steps`
    per update, whatever `n_envs`; SAC: `train_freq` steps of every env.
    """
    hp = hyperparameters
    n_envs = int(hp.get("n_envs", 1))
    if hp.get("n_minibatches") is not None:
        return int(hp["batch_size"]) * int(hp["n_minibatches"]) * int(hp["n_steps"])
    if hp.get("n_steps") is not None:
        return int(hp["n_steps"]) * n_envs
    return int(hp.get("train_freq", 1)) * n_envs


Hyperparameters = PpoHyperparameters | SacHyperparameters
HYPERPARAMETER_TYPES: dict[str, type[PpoHyperparameters] | type[SacHyperparameters]] = {
    "ppo": PpoHyperparameters,
    "sac": SacHyperparameters,
}


def validate_hyperparameters(hp: Hyperparameters) -> None:
    """Refuse values no trainer can train with, naming the key (`ConfigError`)."""
    require(hp.learning_rate > 0, f"`algo.learning_rate` ({hp.learning_rate}) must be > 0")
    gamma_from_one_minus(hp.one_minus_gamma)
    require(hp.batch_size >= 1, f"`algo.batch_size` ({hp.batch_size}) must be >= 1")
    require(hp.n_envs >= 1, f"`algo.n_envs` ({hp.n_envs}) must be >= 1")
    require(hp.training_steps >= 1, f"`algo.training_steps` ({hp.training_steps}) must be >= 1")
    require(
        hp.eval_every_steps >= 1, f"`algo.eval_every_steps` ({hp.eval_every_steps}) must be >= 1"
    )
    if isinstance(hp, PpoHyperparameters):
        require(
            0.0 <= hp.gae_lambda <= 1.0, f"`algo.gae_lambda` ({hp.gae_lambda}) must be in [0, 1]"
        )
        require(hp.clip_range > 0, f"`algo.clip_range` ({hp.clip_range}) must be > 0")
        require(hp.ent_coef >= 0, f"`algo.ent_coef` ({hp.ent_coef}) must be >= 0")
        require(hp.vf_coef >= 0, f"`algo.vf_coef` ({hp.vf_coef}) must be >= 0")
        require(hp.n_epochs >= 1, f"`algo.n_epochs` ({hp.n_epochs}) must be >= 1")
        # SB3 only warns and then trains on a truncated last mini-batch; we refuse instead.
        require(
            hp.n_minibatches is not None or hp.rollout_steps % hp.batch_size == 0,
            f"`algo.batch_size` ({hp.batch_size}) must divide the rollout "
            f"`algo.n_steps * algo.n_envs` ({hp.rollout_steps})",
        )
    else:
        require(0.0 < hp.tau <= 1.0, f"`algo.tau` ({hp.tau}) must be in (0, 1]")
        require(hp.train_freq >= 1, f"`algo.train_freq` ({hp.train_freq}) must be >= 1")
        require(hp.gradient_steps >= 1, f"`algo.gradient_steps` ({hp.gradient_steps}) must be >= 1")
        require(hp.buffer_size >= hp.batch_size, "`algo.buffer_size` must be >= `algo.batch_size`")


def scaled_steps(steps: int, scale: float) -> int:
    """A step count of the baseline at a budget's scale (at least 1)."""
    return max(1, round(steps * scale))


def scale_hyperparameters(hp: Hyperparameters, scale: float) -> Hyperparameters:
    """Scale every step count of the baseline by the budget (learning starts, eval interval)."""
    if scale == 1.0:
        return hp
    training_steps = scaled_steps(hp.training_steps, scale)
    eval_every_steps = scaled_steps(hp.eval_every_steps, scale)
    if isinstance(hp, SacHyperparameters):
        return dataclasses.replace(
            hp,
            training_steps=training_steps,
            eval_every_steps=eval_every_steps,
            learning_starts=scaled_steps(hp.learning_starts, scale),
        )
    return dataclasses.replace(hp, training_steps=training_steps, eval_every_steps=eval_every_steps)
