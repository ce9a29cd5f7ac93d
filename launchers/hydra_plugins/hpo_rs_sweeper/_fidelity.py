"""The Hyperband fidelity schedule: rungs, integer budgets and bracket sizes, computed once.

With eta = 3 and rungs max/9, max/3, max the brackets cycle s = 2, 1, 0 with sizes
(9, 3, 1), (3, 1), (3): 3 + 2 + 3 = 8 full-budget equivalents per cycle, so 50 brackets cost
133 and 30 cost 80 (protocol.md section 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class FidelityError(ValueError):
    """An invalid fidelity range; the message names the key."""


@dataclass(frozen=True)
class Schedule:
    """Integer budgets per rung (ascending) and the bracket sizes per rung."""

    budgets: tuple[int, ...]
    eta: int

    @property
    def s_max(self) -> int:
        """Index of the largest bracket (number of rungs - 1)."""
        return len(self.budgets) - 1

    def bracket_sizes(self, s: int) -> tuple[int, ...]:
        """Configurations per rung of bracket `s` (it starts at rung s_max - s)."""
        first = self.eta**s if s > 0 else self.eta
        return tuple(max(1, first // self.eta**i) for i in range(s + 1))

    def bracket_rungs(self, s: int) -> tuple[int, ...]:
        """Global rung indices of bracket `s`."""
        return tuple(range(self.s_max - s, self.s_max + 1))

    def bracket_s(self, index: int) -> int:
        """Bracket type of the `index`-th bracket: cycles s_max, ..., 0."""
        return self.s_max - index % (self.s_max + 1)

    def total_full_budget_equivalents(self, n_brackets: int) -> float:
        """Full-budget equivalents of the first `n_brackets` brackets, on the nominal rungs."""
        nominal = [self.budgets[-1] / self.eta ** (self.s_max - r) for r in range(self.s_max + 1)]
        total = 0.0
        for index in range(n_brackets):
            s = self.bracket_s(index)
            total += sum(
                n * nominal[r]
                for n, r in zip(self.bracket_sizes(s), self.bracket_rungs(s), strict=True)
            )
        return total / self.budgets[-1]

    def bracket_steps(self, s: int) -> int:
        """Env steps of bracket `s` for one seed, on the integer budgets."""
        return sum(
            n * self.budgets[r]
            for n, r in zip(self.bracket_sizes(s), self.bracket_rungs(s), strict=True)
        )


def make_schedule(max_budget: int, min_budget: int | None, eta: int, quantum: int) -> Schedule:
    """Map the rungs max/eta^k to integer budgets once.

    Each budget is rounded to a multiple of `quantum` (at least one quantum), the list is made
    strictly increasing, and the last budget is exactly `max_budget`.

    Raises:
        FidelityError: for eta < 2, a quantum < 1, or min/max out of order.
    """
    if eta < 2:
        raise FidelityError(f"`hydra.sweeper.fidelity.eta` ({eta}) must be >= 2")
    if quantum < 1:
        raise FidelityError(f"`hydra.sweeper.fidelity.quantum` ({quantum}) must be >= 1")
    if max_budget < 1:
        raise FidelityError(f"`hydra.sweeper.fidelity.max` ({max_budget}) must be >= 1")
    low = max_budget / eta**2 if min_budget is None else min_budget
    if not 0 < low <= max_budget:
        raise FidelityError(
            f"`hydra.sweeper.fidelity.min` ({min_budget}) must be in (0, max={max_budget}]"
        )
    s_max = math.floor(math.log(max_budget / low, eta) + 1e-9)
    budgets: list[int] = []
    for r in range(s_max + 1):
        nominal = max_budget / eta ** (s_max - r)
        rounded = max(quantum, round(nominal / quantum) * quantum)
        budgets.append(min(rounded, max_budget))
    budgets[-1] = max_budget
    unique = sorted(set(budgets))  # rounding may merge rungs at tiny budgets: keep them distinct
    return Schedule(budgets=tuple(unique), eta=eta)
