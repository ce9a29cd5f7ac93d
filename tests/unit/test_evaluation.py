"""Batched evaluation: seeded, order-preserving and independent of the pool size."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.envs.box2d.lunar_lander import heuristic

from hpo_rs.algos.base import EvalPoint, select_checkpoint
from hpo_rs.envs.lunarlander import make_lunarlander
from hpo_rs.evaluation import EpisodeBatch, evaluate_episodes
from hpo_rs.objectives import Direction, Objective


class _Heuristic:
    """Gymnasium's deterministic landing controller, batched; counts batch calls."""

    def __init__(self, env):
        self.env = env.unwrapped
        self.calls = 0
        self.shapes = set()

    def __call__(self, obs):
        self.calls += 1
        self.shapes.add(obs.shape)
        return np.stack([heuristic(self.env, o) for o in obs]).astype(np.float32)


def _pool(n, max_steps=1000):
    return [make_lunarlander("LunarLanderContinuous-v3", max_steps, None, 1000) for _ in range(n)]


def test_results_do_not_depend_on_pool_size():
    seeds = [3, 1, 4, 1, 5, 9, 2]
    one = _pool(1)
    four = _pool(4)
    a = evaluate_episodes(_Heuristic(one[0]), one, seeds)
    policy = _Heuristic(four[0])
    b = evaluate_episodes(policy, four, seeds)
    np.testing.assert_array_equal(a.o_goal, b.o_goal)
    np.testing.assert_array_equal(a.default_return, b.default_return)
    np.testing.assert_array_equal(a.length, b.length)
    assert policy.shapes == {(4, 8)}  # a fixed batch shape: one jit trace
    assert a.o_goal[1] == a.o_goal[3]  # same seed, same episode
    assert (a.o_goal < 1000).any()  # the heuristic lands


def test_truncated_episodes_report_the_time_limit():
    pool = _pool(2, max_steps=20)
    batch = evaluate_episodes(lambda o: np.zeros((len(o), 2), np.float32), pool, [0, 1, 2])
    assert batch.n_episodes == 3
    np.testing.assert_array_equal(batch.o_goal, [1000, 1000, 1000])
    np.testing.assert_array_equal(batch.length, [20, 20, 20])


def test_needs_episodes():
    with pytest.raises(ValueError, match="at least one episode"):
        evaluate_episodes(lambda o: o, _pool(1), [])


def _point(steps, values):
    arr = np.asarray(values, dtype=float)
    return EvalPoint(steps, EpisodeBatch(arr, arr, np.ones(len(arr), np.int64)), float(arr.mean()))


def test_checkpoint_selection_best_and_last():
    points = (_point(10, [500.0]), _point(20, [300.0]), _point(30, [300.0]), _point(40, [900.0]))
    minimise = Objective(Direction.MINIMIZE)
    assert select_checkpoint(points, minimise, "best") == 1  # the first of equal bests
    assert select_checkpoint(points, Objective(Direction.MAXIMIZE), "best") == 3
    assert select_checkpoint(points, minimise, "last") == 3
    with pytest.raises(ValueError, match="allowed: best, last"):
        select_checkpoint(points, minimise, "median")
