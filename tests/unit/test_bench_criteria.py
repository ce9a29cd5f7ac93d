"""The DEHB bench's tail criterion (`tests/benchmarks/dehb_compare.py::tail_test`)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from dehb_compare import tail_test


def test_the_tail_criterion_flags_a_heavier_tail_but_not_one_unlucky_maximum():
    rng = np.random.default_rng(0)
    theirs = rng.lognormal(size=100)
    alike = rng.lognormal(size=100)
    assert tail_test(alike, theirs)[2] > 0.05
    one_worse = alike.copy()
    one_worse[np.argmax(one_worse)] = 10 * theirs.max()  # a worse maximum: luck, not a tail
    assert tail_test(one_worse, theirs)[2] > 0.05
    heavier = alike.copy()
    heavier[:20] = theirs.max() + rng.random(20)  # a fifth of the runs beyond their worst
    above_ours, above_theirs, p = tail_test(heavier, theirs)
    assert above_ours > above_theirs and p < 0.05
