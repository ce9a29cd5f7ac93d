"""One SBX adapter for PPO and SAC: they differ only in their constructor's keyword arguments."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import sbx
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

from hpo_rs.algos.base import Checkpoints, ScalarSink, TrainResult, whole_units
from hpo_rs.envs import make_env
from hpo_rs.evaluation import EpisodeBatch, evaluate_episodes
from hpo_rs.objectives import Objective
from hpo_rs.spec import AlgoSpec, RunSpec

SBX_ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": sbx.PPO, "sac": sbx.SAC}

# Our fields that are no SBX constructor argument (mapped or used by the harness instead).
_HARNESS_FIELDS = frozenset(
    {
        "one_minus_gamma",
        "n_envs",
        "net_arch",
        "training_steps",
        "eval_every_steps",
        "vec_env",
        "n_minibatches",  # Brax only (validated: unset)
        "normalize_observations",  # Brax only (validated: false)
    }
)
VEC_ENVS: dict[str, type[DummyVecEnv] | type[SubprocVecEnv]] = {
    "dummy": DummyVecEnv,
    "subproc": SubprocVecEnv,  # forkserver: safe beside JAX's threads
}


def to_sbx_kwargs(algo: AlgoSpec) -> dict[str, Any]:
    """SBX constructor keyword arguments of `algo`: the only place names are mapped.

    gamma is derived from the searched 1-gamma; the network sizes go to `policy_kwargs`.
    """
    hp = dataclasses.asdict(algo.hyperparameters)
    kwargs = {k: v for k, v in hp.items() if k not in _HARNESS_FIELDS}
    kwargs["gamma"] = algo.gamma
    kwargs["policy_kwargs"] = {"net_arch": list(algo.hyperparameters.net_arch)}
    return kwargs


def sbx_total_timesteps(budget: int, algo: AlgoSpec) -> int:
    """`total_timesteps` for which SB3 trains within one unit of `budget`, never past it.

    SB3 loops `while num_timesteps < total_timesteps`, a whole unit at a time, so it trains
    `ceil(total / unit) * unit` steps; asking for the whole units that fit trains exactly
    that many.
    """
    unit = algo.hyperparameters.rollout_steps  # what SB3's `learn` loop adds per iteration
    return whole_units(budget, unit) * unit


class _PeriodicEvaluation(BaseCallback):
    """Hands the actor's parameters to `checkpoints` every `every_steps` env steps.

    Env steps, not callback calls (a PPO rollout or a SAC step of every env is one call);
    and once at the end.
    """

    def __init__(self, every_steps: int, checkpoints: Checkpoints) -> None:
        super().__init__()
        self._every = every_steps
        self._next = every_steps
        self._checkpoints = checkpoints

    def _record(self) -> None:
        assert self.model is not None
        jax_policy: Any = self.model.policy  # SBX policy: flax train states, not torch modules
        self._checkpoints.record(self.num_timesteps, jax_policy.actor_state.params)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._record()
            while self._next <= self.num_timesteps:
                self._next += self._every
        return True

    def _on_training_end(self) -> None:
        points = self._checkpoints.points
        if not points or points[-1].env_steps != self.num_timesteps:
            self._record()


def pool_size(spec: RunSpec) -> int:
    """Canonical envs the evaluations run on (a saved policy is re-evaluated on as many)."""
    evaluation = spec.evaluation
    return min(evaluation.n_envs, max(evaluation.n_episodes, evaluation.final_n_episodes))


POLICY_FORMAT = "sb3-zip"
"""The policy file: SB3's model file (`sbx.PPO.load`/`sbx.SAC.load`), the selected actor in it."""


def _save_selected(model: BaseAlgorithm, params: Any, path: Path) -> str:
    """Write the model with the selected checkpoint's actor parameters to `path` (a .zip)."""
    jax_policy: Any = model.policy
    jax_policy.actor_state = jax_policy.actor_state.replace(params=params)
    model.save(path)
    return POLICY_FORMAT


class SbxTrainer:
    """Trains SBX PPO or SAC on the shaped env; evaluates on the canonical env."""

    def train(self, spec: RunSpec, objective: Objective, tracker: ScalarSink) -> TrainResult:
        """Train `spec.budget_steps` steps, evaluating periodically; select and re-evaluate.

        Raises:
            KeyError: for an algorithm SBX does not provide here.
        """
        if spec.algo.name not in SBX_ALGORITHMS:
            raise KeyError(
                f"SBX has no `algo.name={spec.algo.name}` here; known: {', '.join(SBX_ALGORITHMS)}"
            )
        start = time.perf_counter()
        hp = spec.algo.hyperparameters
        env_fns: list[Callable[[], gym.Env[Any, Any]]] = [
            partial(make_env, spec.env, reward="shaped")
        ] * hp.n_envs
        # VecMonitor: SB3 logs the training episodes' returns (rollout/ep_rew_mean) from it
        train_env = VecMonitor(VEC_ENVS[hp.vec_env](env_fns))
        eval_envs = [make_env(spec.env, reward="canonical") for _ in range(pool_size(spec))]
        model = SBX_ALGORITHMS[spec.algo.name](
            "MlpPolicy", train_env, seed=spec.seed, verbose=0, **to_sbx_kwargs(spec.algo)
        )

        jax_policy: Any = model.policy  # an SBX (flax) policy; SB3's annotation says torch

        def rollout(params: Any, seeds: tuple[int, ...]) -> EpisodeBatch:
            if params is not jax_policy.actor_state.params:  # a past checkpoint's
                jax_policy.actor_state = jax_policy.actor_state.replace(params=params)
            return evaluate_episodes(
                lambda obs: np.asarray(jax_policy.predict(obs, deterministic=True)[0]),
                eval_envs,
                seeds,
            )

        checkpoints = Checkpoints(spec, objective, tracker, rollout, started=start)
        callback = _PeriodicEvaluation(spec.evaluation.every_steps, checkpoints)
        model.set_logger(sb3_logger(tracker))  # SB3's losses and episode returns, tracked
        try:
            model.learn(
                total_timesteps=sbx_total_timesteps(spec.budget_steps, spec.algo),
                callback=callback,
            )
            # SB3 dumps an off-policy learner's values every 4 episodes: what the last ones
            # recorded (or, in a short training, everything) reaches the tracker here
            if model.logger.name_to_value:
                model.logger.dump(step=int(model.num_timesteps))
            result = checkpoints.result(int(model.num_timesteps))
            return dataclasses.replace(
                result, save_policy=partial(_save_selected, model, result.selected_params)
            )
        finally:
            train_env.close()
            for env in eval_envs:
                env.close()


# SB3's names for returns of the reward it trained on: the shaped one, which changes with the
# weights a sweep searches; tracked under names that say so
SHAPED_NAMES = {
    "rollout/ep_rew_mean": "rollout/ep_rew_mean_shaped",
    "eval/mean_reward": "eval/mean_reward_shaped",
}


class _TrackerOutput(KVWriter):
    """SB3's logger output that forwards every dump to a tracker.

    SB3 imports torch, so the bridge lives with the SBX trainer: Brax jobs and the sweep
    driver never load it.
    """

    def __init__(self, tracker: ScalarSink) -> None:
        self._tracker = tracker

    def write(
        self,
        key_values: dict[str, Any],
        key_excluded: dict[str, tuple[str, ...]],
        step: int = 0,
    ) -> None:
        """Forward the dumped values (SB3's step is its env-step counter)."""
        del key_excluded
        self._tracker.scalars(step, {SHAPED_NAMES.get(k, k): v for k, v in key_values.items()})


def sb3_logger(tracker: ScalarSink) -> Logger:
    """An SB3 logger that records through `tracker` (losses, episode returns, timings)."""
    return Logger(folder=None, output_formats=[_TrackerOutput(tracker)])
