"""DE's variation draw for draw: the reference's order, written out here from its definition.

A trial vector that is only *distributed* like rand1/bin (a - F(b - c), one fresh number for
all resampled components) passes a test that checks the set of possible mutants; it does not
replay the reference's trials. These tests spell out each step on a twin generator.
"""

from __future__ import annotations

import numpy as np
from hydra_plugins.hpo_rs_sweeper._variation import Variation

DIM = 4
F = 0.8
CR = 0.5


def _expected_trial(twin, target, parents):
    a, b, c = parents[twin.choice(len(parents), 3, replace=False)]
    mutant = a + F * (b - c)
    cross = twin.random(DIM) < CR
    if not cross.any():
        cross[twin.integers(DIM)] = True
    trial = np.where(cross, mutant, target)
    outside = (trial < 0) | (trial > 1)
    trial[outside] = twin.random(int(outside.sum()))
    return trial


def test_the_trial_vector_replays_rand1_bin_and_the_random_boundary_fix_draw_for_draw():
    parents = np.random.default_rng(1).random((6, DIM))
    target = np.array([0.0, 1.0, 0.5, 0.25])  # on the bounds: kept, not resampled
    variation = Variation(np.random.default_rng(7), DIM, F, CR)
    twin = np.random.default_rng(7)
    resampled = 0
    for _ in range(200):
        expected = _expected_trial(twin, target, parents)
        out = variation.trial_vector(target, parents)
        np.testing.assert_array_equal(out, expected)
        resampled += int(np.sum(~np.isin(out, target)))
    assert resampled > 0  # the case exercises the boundary fix


def test_the_parent_pool_loses_one_copy_of_its_target_and_is_topped_up_with_fresh_draws():
    target = np.full(DIM, 0.5)
    other = np.full(DIM, 0.1)
    variation = Variation(np.random.default_rng(3), DIM, F, CR)
    twin = np.random.default_rng(3)
    cases = [
        # (pool, what stays of it)
        (np.array([target]), [target]),  # the target alone stays: it is the only parent known
        (np.array([other, target]), [other]),
        (np.array([target, other, target]), [other, target]),  # one copy, the first
        (np.array([other, other + 0.1, other + 0.2, target]), [other, other + 0.1, other + 0.2]),
    ]
    for pool, kept in cases:
        fresh = twin.random((max(0, 3 - len(kept)), DIM))
        np.testing.assert_array_equal(
            variation.without_target(pool, target), np.concatenate([np.array(kept), fresh])
        )
