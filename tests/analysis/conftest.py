"""Fixtures of the analysis tests."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: simulated data are the same on every run."""
    return np.random.default_rng(1234)
