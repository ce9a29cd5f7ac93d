"""Batched evaluation of a policy over many seeded episodes on a pool of environments.

Episode i runs with reset seed `seeds[i]` on whichever of the P envs frees up first, so results
do not depend on the pool size and every checkpoint of a training sees the same episodes.
Inference is one batched call per step over all P envs; finished envs keep their last
observation as padding, so the batch shape (and with it the jitted policy) never changes.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

O_GOAL_INFO_KEY = "o_goal"
"""Info key the env's task-objective wrapper sets on the last step of every episode."""
O_GOAL_DETAILS_INFO_KEY = "o_goal_details"
"""Optional info key beside it: named raw counts behind o_goal (e.g. Wipe's wiped pegs)."""

PolicyFn = Callable[[npt.NDArray[Any]], npt.NDArray[Any]]
"""Batch of observations, shape (P, *obs_shape) -> batch of actions, shape (P, *act_shape)."""


@dataclass(frozen=True)
class EpisodeBatch:
    """Per-episode results of one evaluation, ordered by episode index."""

    o_goal: npt.NDArray[np.float64]  # shape (n,), task objective of each episode
    default_return: npt.NDArray[np.float64]  # shape (n,), undiscounted default-shaped return
    length: npt.NDArray[np.int64]  # shape (n,), env steps of each episode
    details: Mapping[str, npt.NDArray[np.float64]] = field(default_factory=dict)  # each (n,)

    @property
    def n_episodes(self) -> int:
        """Number of episodes."""
        return int(self.o_goal.shape[0])


def evaluate_episodes(
    policy: PolicyFn, envs: Sequence[gym.Env[Any, Any]], seeds: Sequence[int]
) -> EpisodeBatch:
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
        raise ValueError(
            f"need at least one episode and one env, got {n} episodes, {len(envs)} envs"
        )
    pool = envs[: min(len(envs), n)]
    o_goal = np.full(n, np.nan)
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    details: dict[str, npt.NDArray[np.float64]] = {}
    # Episodes go to whichever env frees up first; an episode's outcome depends only on its
    # reset seed (and the deterministic policy), not on the env object that runs it.
    current = list(range(len(pool)))
    next_episode = len(pool)
    active = [True] * len(pool)
    obs = np.stack([env.reset(seed=int(seeds[i]))[0] for env, i in zip(pool, current, strict=True)])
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
                    raise KeyError(f"{env} did not report info[{O_GOAL_INFO_KEY!r}] at episode end")
                o_goal[episode] = float(info[O_GOAL_INFO_KEY])
                for name, value in info.get(O_GOAL_DETAILS_INFO_KEY, {}).items():
                    details.setdefault(name, np.full(n, np.nan))[episode] = float(value)
                if next_episode < n:
                    current[j] = next_episode
                    next_obs, _ = env.reset(seed=int(seeds[next_episode]))
                    next_episode += 1
                else:
                    active[j] = False
                    continue  # keep the last observation as padding
            obs[j] = next_obs
    return EpisodeBatch(o_goal=o_goal, default_return=returns, length=lengths, details=details)
