"""Which kind a higher rung's trial into a full slot is, chosen by the kinds' recent wins.

A promotion, a mutation with the rung below's parents (the reference's rule) or a mutation
with the rung's own parents, each with the share its recent wins earned at that rung:
probability matching, as SaDE (Qin and Suganthan 2009) chooses its strategies. Promotions
stay where the fidelities agree; own-rung evolution takes over where low fidelities mislead.
"""

from __future__ import annotations

from collections import deque

import numpy as np

SUCCESS_WINDOW = 10  # recent selections per rung and kind that set the kinds' shares
# what a higher rung's trial into a full slot can be; each earns its share by its wins there
HIGHER_RUNG_KINDS = ("promotion", "mutation", "mutation_same_rung")


def kind_of(origin: str) -> str:
    """The higher-rung kind a trial's origin counts for (a fallback counts as a mutation)."""
    if origin == "promotion" or origin.startswith("mutation_same_rung"):
        return origin.removesuffix("_redrawn")
    return "mutation"


class KindShares:
    """Per rung, whether recent trials of each kind won their slot (SaDE's memory)."""

    def __init__(self, n_rungs: int) -> None:
        self.wins: list[dict[str, deque[bool]]] = [
            {kind: deque(maxlen=SUCCESS_WINDOW) for kind in HIGHER_RUNG_KINDS}
            for _ in range(n_rungs)
        ]

    def record(self, rung: int, origin: str, won: bool) -> None:
        """A told trial of `origin` at `rung` won (or lost) the slot it aimed at."""
        self.wins[rung][kind_of(origin)].append(won)

    def shares(self, rung: int) -> dict[str, float]:
        """P(each kind) at a full slot of `rung`.

        Laplace-smoothed win rates over the last `SUCCESS_WINDOW` of each kind (SaDE's
        learning period), normalised.
        """
        rate = {kind: (sum(wins) + 1) / (len(wins) + 2) for kind, wins in self.wins[rung].items()}
        total = sum(rate.values())
        return {kind: r / total for kind, r in rate.items()}

    def choose(self, rung: int, rng: np.random.Generator) -> str:
        """One kind, drawn with the shares it has earned at `rung`."""
        shares = self.shares(rung)
        return str(rng.choice(list(shares), p=list(shares.values())))
