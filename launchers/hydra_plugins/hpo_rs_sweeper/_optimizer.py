"""Our DEHB core (and random search) behind ask/tell.

DEHB (Awad et al., 2021): differential evolution inside Hyperband brackets. Each rung keeps
a population. Until a rung's population is full, a bracket's first rung samples at random
and its later rungs promote the best configurations of the rung below (successive halving).
Once it is full, every new trial is a DE (rand1_bin) mutant competing with one population
member (its target) and replacing it when at least as good; the mutation parents are the
best of the next lower rung's population (the rung's own at the lowest budget), topped up
from all rungs' populations when fewer than three, as the reference implementation does.
Fitness is minimised.

Every random choice is drawn from one seeded generator inside `ask`, and `tell` draws
nothing, so replaying the same sequence of asks and tells rebuilds the exact state (resume).
Trials are keyed by id; nothing is matched by configuration.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from ConfigSpace import CategoricalHyperparameter, ConfigurationSpace
from hydra_plugins.hpo_rs_sweeper._fidelity import Schedule


@dataclass(frozen=True)
class Trial:
    """One configuration at one budget, as asked."""

    trial_id: int
    bracket: int  # bracket index, 0-based
    rung: int  # global rung index (0 = smallest budget)
    budget: int
    vector: tuple[float, ...]  # the configuration in [0, 1]^d
    config: dict[str, Any]  # parameter path -> typed value
    origin: str  # random | promotion | mutation
    target: int | None = None  # population slot it competes for (DE), if any


def vector_to_config(space: ConfigurationSpace, vector: npt.NDArray[np.float64]) -> dict[str, Any]:
    """Typed parameter values of a vector in [0, 1]^d (hyperparameters in sorted name order)."""
    config: dict[str, Any] = {}
    for u, hp in zip(vector, sorted(space.values(), key=lambda h: h.name), strict=True):
        if isinstance(hp, CategoricalHyperparameter):
            index = min(int(u * len(hp.choices)), len(hp.choices) - 1)
            value = hp.choices[index]
        else:
            value = hp.to_value(np.float64(u))
        config[hp.name] = value.item() if isinstance(value, np.generic) else value
    return config


def derive_seed(values: dict[str, Any], sweep_seed: int) -> int:
    """A seed from explicit inputs: a configuration's parameter values and the sweep seed.

    Used for random reward weights (DEHB/RS): the same hyperparameters keep the same weights
    across seeds and budgets. Canonical JSON, so dict order and int/float spelling of equal
    numbers do not matter.
    """
    canonical = json.dumps(
        {
            k: float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v
            for k, v in sorted(values.items())
        },
        sort_keys=True,
    )
    digest = hashlib.sha256(f"{sweep_seed}|{canonical}".encode()).digest()
    return int.from_bytes(digest[:8], "little") % 2**32


@dataclass
class _Bracket:
    index: int
    s: int
    rungs: tuple[int, ...]
    sizes: tuple[int, ...]
    asked: list[list[int]] = field(default_factory=list)  # trial ids per bracket rung
    promoted: list[list[tuple[float, ...]]] = field(default_factory=list)


class DEHB:
    """DEHB with ask/tell; see the module docstring."""

    def __init__(
        self,
        space: ConfigurationSpace,
        schedule: Schedule,
        seed: int,
        *,
        mutation_factor: float = 0.2,
        crossover_prob: float = 0.5,
        max_brackets: int | None = None,
    ) -> None:
        self.space = space
        self.schedule = schedule
        self.dim = len(list(space.values()))
        self.rng = np.random.default_rng(seed)
        self.mutation_factor = mutation_factor
        self.crossover_prob = crossover_prob
        self.max_brackets = max_brackets
        n_rungs = schedule.s_max + 1
        capacity = [0] * n_rungs
        for s in range(schedule.s_max + 1):
            for size, rung in zip(
                schedule.bracket_sizes(s), schedule.bracket_rungs(s), strict=True
            ):
                capacity[rung] = max(capacity[rung], size)
        self.capacity = capacity
        self.population: list[list[tuple[tuple[float, ...], float]]] = [[] for _ in range(n_rungs)]
        self._next_slot = [0] * n_rungs
        self.brackets: list[_Bracket] = []
        self.trials: dict[int, Trial] = {}
        self.fitness: dict[int, float] = {}

    # ---- public API ------------------------------------------------------------------------

    def ask(self) -> Trial | None:
        """The next trial that can run now, or None while everything left waits for results."""
        for bracket in self.brackets:
            trial = self._ask_in(bracket)
            if trial is not None:
                return trial
        if self.max_brackets is not None and len(self.brackets) >= self.max_brackets:
            return None
        s = self.schedule.bracket_s(len(self.brackets))
        bracket = _Bracket(
            len(self.brackets),
            s,
            self.schedule.bracket_rungs(s),
            self.schedule.bracket_sizes(s),
            asked=[[] for _ in range(s + 1)],
            promoted=[[] for _ in range(s + 1)],
        )
        self.brackets.append(bracket)
        return self._ask_in(bracket)

    def tell(self, trial_id: int, fitness: float) -> None:
        """Record the (minimised) fitness of trial `trial_id`; draws no random numbers."""
        if trial_id not in self.trials:
            raise KeyError(f"unknown trial {trial_id}")
        if trial_id in self.fitness:
            raise ValueError(f"trial {trial_id} was already told")
        if math.isnan(fitness):
            raise ValueError(f"trial {trial_id}: fitness is NaN; apply the failure policy first")
        trial = self.trials[trial_id]
        self.fitness[trial_id] = fitness
        pop = self.population[trial.rung]
        if trial.target is None or trial.target >= len(pop):
            if len(pop) < self.capacity[trial.rung]:
                pop.append((trial.vector, fitness))
        elif fitness <= pop[trial.target][1]:
            pop[trial.target] = (trial.vector, fitness)

    def is_finished(self) -> bool:
        """All brackets allowed have been asked and told."""
        if self.max_brackets is None or len(self.brackets) < self.max_brackets:
            return False
        return all(len(b.asked[-1]) == b.sizes[-1] for b in self.brackets) and len(
            self.fitness
        ) == len(self.trials)

    def incumbent(self, any_fidelity: bool = False) -> tuple[Trial, float] | None:
        """Best trial at the maximum fidelity (or, as a diagnostic, at any fidelity)."""
        told = [
            (self.trials[t], f)
            for t, f in self.fitness.items()
            if any_fidelity or self.trials[t].rung == self.schedule.s_max
        ]
        if not told:
            return None
        return min(told, key=lambda tf: (tf[1], tf[0].trial_id))

    # ---- internals -------------------------------------------------------------------------

    def next_budget(self) -> int | None:
        """The budget the next `ask` would return, without asking (None: nothing can run now)."""
        for bracket in self.brackets:
            k = self._ready_rung(bracket)
            if k is not None:
                return self.schedule.budgets[bracket.rungs[k]]
        if self.max_brackets is not None and len(self.brackets) >= self.max_brackets:
            return None
        return self.schedule.budgets[
            self.schedule.bracket_rungs(self.schedule.bracket_s(len(self.brackets)))[0]
        ]

    def _ready_rung(self, bracket: _Bracket) -> int | None:
        for k in range(len(bracket.rungs)):
            if len(bracket.asked[k]) < bracket.sizes[k]:
                return k if k == 0 or self._rung_complete(bracket, k - 1) else None
            if not self._rung_complete(bracket, k):
                return None
        return None

    def _ask_in(self, bracket: _Bracket) -> Trial | None:
        k = self._ready_rung(bracket)
        if k is None:
            return None
        if k > 0 and not bracket.promoted[k]:
            bracket.promoted[k] = self._promote(
                bracket, k
            )  # promotions wait for the whole rung below
        return self._new_trial(bracket, k, bracket.rungs[k])

    def _rung_complete(self, bracket: _Bracket, k: int) -> bool:
        return len(bracket.asked[k]) == bracket.sizes[k] and all(
            t in self.fitness for t in bracket.asked[k]
        )

    def _promote(self, bracket: _Bracket, k: int) -> list[tuple[float, ...]]:
        """The best of the rung below, for promotion to rung k of the bracket.

        Configurations the higher rung's population already holds go last (diversity, as in
        the reference implementation).
        """
        below = [
            self.trials[t].vector
            for t in sorted(bracket.asked[k - 1], key=lambda t: (self.fitness[t], t))
        ]
        present = {v for v, _ in self.population[bracket.rungs[k]]}
        ordered = [v for v in below if v not in present] + [v for v in below if v in present]
        return ordered[: bracket.sizes[k]]

    def _new_trial(self, bracket: _Bracket, k: int, rung: int) -> Trial:
        position = len(bracket.asked[k])
        pop = self.population[rung]
        target: int | None = None
        if len(pop) < self.capacity[rung]:
            if k == 0:
                vector, origin = self.rng.random(self.dim), "random"
            else:
                vector, origin = np.asarray(bracket.promoted[k][position]), "promotion"
        else:
            target = self._next_slot[rung]
            self._next_slot[rung] = (target + 1) % len(pop)
            parents = self._parents(rung, bracket.sizes[k])
            vector, origin = self._mutate_and_cross(np.asarray(pop[target][0]), parents), "mutation"
        trial = Trial(
            trial_id=len(self.trials),
            bracket=bracket.index,
            rung=rung,
            budget=self.schedule.budgets[rung],
            vector=tuple(float(x) for x in vector),
            config=vector_to_config(self.space, vector),
            origin=origin,
            target=target,
        )
        self.trials[trial.trial_id] = trial
        bracket.asked[k].append(trial.trial_id)
        return trial

    def _parents(self, rung: int, n: int) -> list[tuple[float, ...]]:
        """Mutation parents: the best `n` of the next lower rung's population.

        At the lowest budget the rung's own population; topped up from the global population
        (every rung) when fewer than three, as DEHB's reference implementation keeps diversity.
        """
        source = self.population[rung - 1] if rung > 0 else self.population[rung]
        parents = [v for v, _ in sorted(source, key=lambda vf: vf[1])[:n]]
        if len(parents) < 3:
            pool = [v for population in self.population for v, _ in population]
            picks = self.rng.choice(len(pool), min(len(pool), 4 - len(parents)), replace=False)
            parents += [pool[i] for i in picks]
        return parents

    def _mutate_and_cross(
        self, target: npt.NDArray[np.float64], parents: list[tuple[float, ...]]
    ) -> npt.NDArray[np.float64]:
        pool = np.asarray(parents, dtype=float)
        if len(pool) >= 3:
            a, b, c = pool[self.rng.choice(len(pool), 3, replace=False)]
        else:  # too few parents: fill with random vectors (DEHB does the same)
            extra = self.rng.random((3 - len(pool), self.dim))
            a, b, c = np.concatenate([pool.reshape(-1, self.dim), extra])[:3]
        mutant = a + self.mutation_factor * (b - c)
        outside = (mutant < 0) | (mutant > 1)
        mutant[outside] = self.rng.random(int(outside.sum()))  # DEHB's boundary fix: resample
        cross = self.rng.random(self.dim) < self.crossover_prob
        cross[self.rng.integers(self.dim)] = True  # at least one component from the mutant
        return np.where(cross, mutant, target)


class RandomSearch:
    """Uniform random configurations at the full budget, with the same interface as DEHB."""

    def __init__(
        self, space: ConfigurationSpace, schedule: Schedule, seed: int, *, max_trials: int | None
    ) -> None:
        self.space = space
        self.schedule = schedule
        self.dim = len(list(space.values()))
        self.rng = np.random.default_rng(seed)
        self.max_trials = max_trials
        self.trials: dict[int, Trial] = {}
        self.fitness: dict[int, float] = {}

    def next_budget(self) -> int | None:
        """The budget of the next `ask` (None once `max_trials` were asked)."""
        if self.max_trials is not None and len(self.trials) >= self.max_trials:
            return None
        return self.schedule.budgets[-1]

    def ask(self) -> Trial | None:
        """A fresh random configuration at the maximum budget (None once `max_trials` asked)."""
        if self.max_trials is not None and len(self.trials) >= self.max_trials:
            return None
        vector = self.rng.random(self.dim)
        trial = Trial(
            len(self.trials),
            bracket=len(self.trials),
            rung=self.schedule.s_max,
            budget=self.schedule.budgets[-1],
            vector=tuple(float(x) for x in vector),
            config=vector_to_config(self.space, vector),
            origin="random",
        )
        self.trials[trial.trial_id] = trial
        return trial

    def tell(self, trial_id: int, fitness: float) -> None:
        """Record a trial's fitness."""
        if trial_id in self.fitness:
            raise ValueError(f"trial {trial_id} was already told")
        self.fitness[trial_id] = fitness

    def is_finished(self) -> bool:
        """All allowed trials were asked and told."""
        return self.max_trials is not None and len(self.fitness) >= self.max_trials

    def incumbent(self, any_fidelity: bool = False) -> tuple[Trial, float] | None:
        """Best trial so far (all are at the maximum fidelity)."""
        del any_fidelity
        if not self.fitness:
            return None
        best = min(self.fitness.items(), key=lambda tf: (tf[1], tf[0]))
        return self.trials[best[0]], best[1]
