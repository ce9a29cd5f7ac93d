"""Our DEHB core (and random search) behind ask/tell.

DEHB (Awad, Mallik, Hutter, IJCAI 2021): differential evolution inside Hyperband brackets.
Each rung (fidelity) keeps a population. Selection follows the reference implementation
(`dehb` 0.0.5 / 0.1.2, `DEHB._acquire_config`):
- a bracket's first rung evolves from its own fidelity's population; a higher rung of a
  bracket from the best members of the next lower fidelity's population, as many as the rung
  has configurations (the ones successive halving would promote);
- the target (the population slot the new trial competes for, taken in turn) is not one of
  its own parents; a parent pool of fewer than three is filled with fresh random vectors;
- rand1 mutation, binomial crossover (one component forced from the mutant only when none
  crossed), then each component outside [0, 1] resampled uniformly (boundary fix "random");
- the trial replaces its target when at least as good (fitness is minimised).

Differences from the reference, each measured by `make bench-dehb` (README, Performance):
- Until a rung's population is full, a bracket's first rung samples uniformly and its higher
  rungs promote the best of the rung below (successive halving). The reference starts every
  population as random vectors of fitness inf and evolves against them; a mutant of random
  vectors crossed with a random vector is itself a random vector, so both begin with random
  search, and ours never spends a training on a vector that only fills a slot.
- A filler parent is a fresh random vector; the reference fills with mutants of the global
  population (close to existing members), which collapsed the three-member full-budget
  population in a fifth of the runs on the misleading-fidelity problems.
- No wasted trainings: a (configuration, budget) pair that was asked before (finished,
  failed or in flight) is never asked again. A duplicate mutant is redrawn up to
  `MAX_REDRAWS` times (origin `mutation_redrawn`), then replaced by fresh random vectors
  (origin `random_fallback`); a promotion candidate already run at the higher budget is
  skipped for the next best. Only a finite space with no unasked configuration left gives a
  duplicate (origin `exhausted`). The reference re-evaluates such pairs.

Every random choice is drawn from one seeded generator inside `ask`, and `tell` draws
nothing, so replaying the same sequence of asks and tells rebuilds the exact state (resume).
Trials are keyed by id; configurations are compared only to avoid duplicates.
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


MAX_REDRAWS = 10  # mutant redraws, then fresh random vectors, before a duplicate is accepted
MIN_PARENTS = 3  # rand1 needs three distinct parents


def config_key(config: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    """A hashable identity of a typed configuration (what a training actually receives)."""
    return tuple(sorted(config.items()))


@dataclass
class _Bracket:
    index: int
    s: int
    rungs: tuple[int, ...]
    sizes: tuple[int, ...]
    asked: list[list[int]] = field(default_factory=list)  # trial ids per bracket rung
    # promotion candidates per bracket rung, best first; taken from the front as asked
    candidates: list[list[tuple[float, ...]] | None] = field(default_factory=list)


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
        self._asked: set[tuple[int, tuple[tuple[str, Any], ...]]] = set()  # (rung, config)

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
            candidates=[None] * (s + 1),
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
        """Best trial at the maximum fidelity, or at any fidelity (the study's rule)."""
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
        return self._new_trial(bracket, k, bracket.rungs[k])

    def _rung_complete(self, bracket: _Bracket, k: int) -> bool:
        return len(bracket.asked[k]) == bracket.sizes[k] and all(
            t in self.fitness for t in bracket.asked[k]
        )

    def _is_new(self, rung: int, vector: npt.NDArray[np.float64]) -> bool:
        return (rung, config_key(vector_to_config(self.space, vector))) not in self._asked

    def _promotion(self, bracket: _Bracket, k: int, rung: int) -> npt.NDArray[np.float64] | None:
        """The best configuration of the rung below not yet asked at this rung's budget.

        Successive halving: the candidates, ranked once the whole rung below has finished,
        are taken best first; one another bracket already ran at this budget is skipped for
        the next best (the reference skips those in the higher rung's population).
        """
        if bracket.candidates[k] is None:
            bracket.candidates[k] = [
                self.trials[t].vector
                for t in sorted(bracket.asked[k - 1], key=lambda t: (self.fitness[t], t))
            ]
        queue = bracket.candidates[k]
        assert queue is not None
        while queue:
            vector = np.asarray(queue.pop(0))
            if self._is_new(rung, vector):
                return vector
        return None

    def _new_trial(self, bracket: _Bracket, k: int, rung: int) -> Trial:
        pop = self.population[rung]
        target: int | None = None
        vector: npt.NDArray[np.float64] | None = None
        if len(pop) < self.capacity[rung]:
            if k == 0:
                vector, origin = self._fresh_random(rung, "random")
            else:
                vector, origin = self._promotion(bracket, k, rung), "promotion"
                if vector is None:
                    vector, origin = self._fresh_random(rung, "random_fallback")
        else:
            target = self._next_slot[rung]
            self._next_slot[rung] = (target + 1) % len(pop)
            vector, origin = self._evolve(bracket, k, rung, np.asarray(pop[target][0]))
        config = vector_to_config(self.space, vector)
        self._asked.add((rung, config_key(config)))
        trial = Trial(
            trial_id=len(self.trials),
            bracket=bracket.index,
            rung=rung,
            budget=self.schedule.budgets[rung],
            vector=tuple(float(x) for x in vector),
            config=config,
            origin=origin,
            target=target,
        )
        self.trials[trial.trial_id] = trial
        bracket.asked[k].append(trial.trial_id)
        return trial

    def _fresh_random(self, rung: int, origin: str) -> tuple[npt.NDArray[np.float64], str]:
        """A uniform vector whose configuration is new at this rung (`exhausted` if none is)."""
        for _ in range(MAX_REDRAWS):
            vector = self.rng.random(self.dim)
            if self._is_new(rung, vector):
                return vector, origin
        return vector, "exhausted"

    def _evolve(
        self, bracket: _Bracket, k: int, rung: int, target: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], str]:
        """A DE trial vector for `target`, redrawn while its configuration was asked before."""
        parents = self._parents(bracket, k, rung, target)
        for attempt in range(MAX_REDRAWS):
            vector = self._mutate_and_cross(target, parents)
            if self._is_new(rung, vector):
                return vector, "mutation" if attempt == 0 else "mutation_redrawn"
        return self._fresh_random(rung, "random_fallback")

    def _parents(
        self, bracket: _Bracket, k: int, rung: int, target: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """The mutation parent pool (reference: `DEHB._acquire_config`, `_sample_population`).

        The best `n` of the own fidelity's population for a bracket's first rung, of the next
        lower fidelity's for its higher rungs (n: the rung's size); fewer than three are
        filled with fresh random vectors (one more than needed, as the reference); the target
        itself is removed once.
        """
        source = self.population[rung] if k == 0 else self.population[bracket.rungs[k - 1]]
        best = [v for v, _ in sorted(source, key=lambda vf: vf[1])[: bracket.sizes[k]]]
        pool = np.asarray(best, dtype=float).reshape(-1, self.dim)
        if len(pool) < MIN_PARENTS:
            pool = np.concatenate([pool, self.rng.random((MIN_PARENTS - len(pool) + 1, self.dim))])
        same = np.flatnonzero(np.all(pool == target, axis=1))
        if len(same) and len(pool) > 1:
            pool = np.delete(pool, same[0], axis=0)
        if len(pool) < MIN_PARENTS:
            pool = np.concatenate([pool, self.rng.random((MIN_PARENTS - len(pool), self.dim))])
        return pool

    def _mutate_and_cross(
        self, target: npt.NDArray[np.float64], parents: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """rand1 mutation, binomial crossover, random boundary fix (the reference's order)."""
        a, b, c = parents[self.rng.choice(len(parents), 3, replace=False)]
        mutant = a + self.mutation_factor * (b - c)
        cross = self.rng.random(self.dim) < self.crossover_prob
        if not cross.any():
            cross[self.rng.integers(self.dim)] = True
        trial = np.where(cross, mutant, target)
        outside = (trial < 0) | (trial > 1)
        trial[outside] = self.rng.random(int(outside.sum()))
        return trial


class RandomSearch:
    """Uniform random configurations at the full budget (none asked twice), DEHB's interface."""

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
        self._asked: set[tuple[tuple[str, Any], ...]] = set()

    def next_budget(self) -> int | None:
        """The budget of the next `ask` (None once `max_trials` were asked)."""
        if self.max_trials is not None and len(self.trials) >= self.max_trials:
            return None
        return self.schedule.budgets[-1]

    def ask(self) -> Trial | None:
        """A fresh random configuration at the maximum budget (None once `max_trials` asked)."""
        if self.max_trials is not None and len(self.trials) >= self.max_trials:
            return None
        origin = "exhausted"  # a finite space with every configuration asked
        for _ in range(MAX_REDRAWS):
            vector = self.rng.random(self.dim)
            config = vector_to_config(self.space, vector)
            if config_key(config) not in self._asked:
                origin = "random"
                break
        self._asked.add(config_key(config))
        trial = Trial(
            len(self.trials),
            bracket=len(self.trials),
            rung=self.schedule.s_max,
            budget=self.schedule.budgets[-1],
            vector=tuple(float(x) for x in vector),
            config=config,
            origin=origin,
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
