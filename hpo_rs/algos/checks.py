"""What one trainer family cannot do, refused before anything is compiled.

Light on purpose (no JAX, SBX or Brax import): `hpo_rs.run.prepare` runs these for the
sweeper's task check too. The trainer registry binds each to its family.
"""

from __future__ import annotations

from hpo_rs.hyperparameters import Hyperparameters, PpoHyperparameters
from hpo_rs.typed import require


def check_sbx(hp: Hyperparameters) -> None:
    """SBX (SB3's API on JAX): raw observations, SB3's mini-batching and gradient clipping."""
    require(
        not hp.normalize_observations,
        "`algo.normalize_observations` is a Brax option; SBX trains on raw observations",
    )
    if isinstance(hp, PpoHyperparameters):
        require(hp.max_grad_norm is not None, "SBX PPO needs a number `algo.max_grad_norm`")
        require(
            hp.n_minibatches is None,
            "`algo.n_minibatches` is a Brax option; SBX derives minibatches from `algo.batch_size`",
        )


def check_brax(hp: Hyperparameters) -> None:
    """Brax: vectorised in JAX; PPO's batch layout; SAC updates after every step."""
    require(hp.vec_env == "dummy", "`algo.vec_env` is an SBX option; Brax vectorises in JAX")
    if isinstance(hp, PpoHyperparameters):
        require(
            hp.n_minibatches is not None and hp.n_minibatches >= 1,
            "Brax PPO needs `algo.n_minibatches` >= 1",
        )
        assert hp.n_minibatches is not None
        require(
            hp.batch_size * hp.n_minibatches % hp.n_envs == 0,
            f"`algo.batch_size * algo.n_minibatches` ({hp.batch_size} * {hp.n_minibatches}) "
            f"must be a multiple of `algo.n_envs` ({hp.n_envs}) for Brax PPO",
        )
    else:
        require(
            hp.train_freq == 1,
            f"`algo.train_freq` ({hp.train_freq}) must be 1 for Brax SAC: it updates "
            "`algo.gradient_steps` times after every step of all envs",
        )


def check_rejax(hp: Hyperparameters) -> None:
    """rejax: vectorised in JAX, SB3's minibatching, advantages always normalised.

    (That `algo.batch_size` divides the rollout, the run spec checks for every trainer.)

    SAC: its entropy coefficient always tuned, one collection step of every env per round.
    """
    require(hp.vec_env == "dummy", "`algo.vec_env` is an SBX option; rejax vectorises in JAX")
    if isinstance(hp, PpoHyperparameters):
        require(
            hp.n_minibatches is None,
            "`algo.n_minibatches` is a Brax option; rejax PPO derives minibatches from "
            "`algo.batch_size`",
        )
        require(
            hp.normalize_advantage,
            "`algo.normalize_advantage` must be true for rejax PPO (it always normalises)",
        )
    else:
        require(
            hp.train_freq == 1,
            f"`algo.train_freq` ({hp.train_freq}) must be 1 for rejax SAC: it updates "
            "`algo.gradient_steps` times after every step of all envs",
        )
        require(
            hp.ent_coef == "auto",
            f"`algo.ent_coef` is {hp.ent_coef!r}; rejax SAC always tunes it (auto)",
        )
