"""Batched evaluation of a policy over many seeded episodes on a pool of environments.

Episode i runs on env i % P with reset seed `seeds[i]`, so results do not depend on timing and
every checkpoint of a training sees the same episodes. Inference is one batched call per step
over all P envs; finished envs keep their last observation as padding so the batch shape (and
with it the jitted policy) never changes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

O_GOAL_INFO_KEY = "o_goal"
"""Info key the env's task-objective wrapper sets on the last step of every episode."""

PolicyFn = Callable[[npt.NDArray[Any]], npt.NDArray[Any]]
"""Batch of observations, shape (P, *obs_shape) -> batch of actions, shape (P, *act_shape)."""


@dataclass(frozen=True)
class EpisodeBatch:
    """Per-episode results of one evaluation, ordered by episode index."""

    o_goal: npt.NDArray[np.float64]  # shape (n,), task objective of each episode
    default_return: npt.NDArray[np.float64]  # shape (n,), undiscounted default-shaped return
    length: npt.NDArray[np.int64]  # shape (n,), env steps of each episode

    @property
    def n_episodes(self) -> int:
        """Number of episodes."""
        return int(self.o_goal.shape[0])


def evaluate_episodes(policy: PolicyFn, envs: Sequence[gym.Env[Any, Any]], seeds: Sequence[int]) -> EpisodeBatch:
    """Run `len(seeds)` episodes with deterministic `policy` on the env pool `envs`.

    Args:
        policy: batched, deterministic policy.
        envs: P canonical-reward envs whose task wrapper reports `info["o_goal"]` at episode end.
        seeds: reset seed of each episode.

    Returns:
        The episodes' o_goal, default-shaped return and length.
    """
    n = len(seeds)
    if n < 1 or not envs:
        raise ValueError(f"need at least one episode and one env, got {n} episodes, {len(envs)} envs")
    pool = envs[: min(len(envs), n)]
    o_goal = np.full(n, np.nan)
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    queue = [list(range(j, n, len(pool))) for j in range(len(pool))]
    current = [q.pop(0) for q in queue]
    active = [True] * len(pool)
    first_obs = [env.reset(seed=int(seeds[i]))[0] for env, i in zip(pool, current, strict=True)]
    obs = np.stack(first_obs)
    while any(active):
        actions = policy(obs)
        for j, env in enumerate(pool):
            if not active[j]:
                continue
            episode = current[j]
            next_obs, reward, terminated, truncated, info = env.step(actions[j])
            returns[episode] += float(reward)
            lengths[episode] += 1
            if terminated or truncated:
                if O_GOAL_INFO_KEY not in info:
                    raise KeyError(f"env {env} did not report info[{O_GOAL_INFO_KEY!r}] at episode end")
                o_goal[episode] = float(info[O_GOAL_INFO_KEY])
                if queue[j]:
                    current[j] = queue[j].pop(0)
                    next_obs, _ = env.reset(seed=int(seeds[current[j]]))
                else:
                    active[j] = False
                    continue  # keep the last observation as padding
            obs[j] = next_obs
    return EpisodeBatch(o_goal=o_goal, default_return=returns, length=lengths)
