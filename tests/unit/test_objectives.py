"""Objectives and direction on literal per-episode arrays."""

from __future__ import annotations

import numpy as np
import pytest

from hpo_rs.objectives import Direction, Objective


def test_single_objective_is_the_mean():
    o = [100.0, 200.0, 300.0]
    assert Objective(Direction.MINIMIZE)(o) == 200.0
    assert Objective(Direction.MAXIMIZE)(o) == 200.0


def test_multi_objective_penalises_spread_towards_worse():
    o = np.array([100.0, 300.0])  # mean 200, population std 100
    assert Objective(Direction.MINIMIZE, 1.0, 1.0)(o) == 300.0  # landing time: E + sigma
    assert Objective(Direction.MAXIMIZE, 1.0, 1.0)(o) == 100.0  # return: E - sigma
    assert Objective(Direction.MINIMIZE, 0.5, 0.5)(o) == 150.0  # the authors' scalarisation


def test_is_better_follows_direction():
    assert Objective(Direction.MINIMIZE).is_better(150.0, 200.0)
    assert not Objective(Direction.MINIMIZE).is_better(200.0, 150.0)
    assert Objective(Direction.MAXIMIZE).is_better(200.0, 150.0)
    assert not Objective(Direction.MAXIMIZE).is_better(150.0, 150.0)


def test_empty_episode_array_is_an_error():
    with pytest.raises(ValueError, match="non-empty"):
        Objective(Direction.MINIMIZE)([])
