"""Differential evolution's variation on [0, 1]^d, as the reference `dehb` applies it.

rand1 mutation, binomial crossover (one component forced from the mutant only when none
crossed), then each component outside [0, 1] resampled uniformly (boundary fix "random"); and
the parent pool less its target, topped up with fresh random vectors. Every draw comes from
the optimiser's own generator, in the reference's order, so a replay rebuilds the same trials.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

MIN_PARENTS = 3  # rand1 needs three distinct parents


@dataclass(frozen=True)
class Variation:
    """rand1/bin with the random boundary fix, drawing from the optimiser's generator."""

    rng: np.random.Generator
    dim: int
    mutation_factor: float
    crossover_prob: float

    def mutant(self, parents: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """rand1: a + F (b - c) of three distinct parents (not yet repaired to [0, 1])."""
        # numpy reads replace=None as False, so that mutant draws the same parents.
        a, b, c = parents[self.rng.choice(len(parents), 3, replace=False)]  # pragma: no mutate
        return np.asarray(a + self.mutation_factor * (b - c))

    def trial_vector(
        self, target: npt.NDArray[np.float64], parents: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """rand1 mutation, binomial crossover, random boundary fix (the reference's order)."""
        mutant = self.mutant(parents)
        # `<=` differs only where a draw in [0, 1) equals the rate exactly (p = 2**-53).
        cross = self.rng.random(self.dim) < self.crossover_prob  # pragma: no mutate
        if not cross.any():
            cross[self.rng.integers(self.dim)] = True
        trial = np.where(cross, mutant, target)
        outside = (trial < 0) | (trial > 1)
        trial[outside] = self.rng.random(int(outside.sum()))
        return trial

    def without_target(
        self, pool: npt.NDArray[np.float64], target: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """`pool` less one copy of the target, topped up to three with fresh random vectors."""
        pool = pool.reshape(-1, self.dim)  # pragma: no mutate (numpy reads any negative as -1)
        same = np.flatnonzero(np.all(pool == target, axis=1))
        if len(same) and len(pool) > 1:
            pool = np.delete(pool, same[0], axis=0)
        # `<=` adds zero fresh rows to a full pool, which draws nothing.
        if len(pool) < MIN_PARENTS:  # pragma: no mutate
            pool = np.concatenate([pool, self.rng.random((MIN_PARENTS - len(pool), self.dim))])
        return pool
