"""Random search behind DEHB's ask/tell interface (the study's baseline optimiser)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from ConfigSpace import ConfigurationSpace
from hydra_plugins.hpo_rs_sweeper._fidelity import Schedule
from hydra_plugins.hpo_rs_sweeper._trials import Best, Trial, config_key, draw_new, vector_to_config


class RandomSearch:
    """Uniform random configurations at the full budget (none asked twice), DEHB's interface."""

    name = "random"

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
        self._warm: list[npt.NDArray[np.float64]] = []

    def warm_start(self, vectors: list[npt.NDArray[np.float64]]) -> None:
        """Configurations (as vectors, best first) asked before any random draw."""
        self._warm = [np.asarray(v, dtype=np.float64) for v in vectors]

    def next_budget(self) -> int | None:
        """The budget of the next `ask` (None once `max_trials` were asked)."""
        if self.max_trials is not None and len(self.trials) >= self.max_trials:
            return None
        return self.schedule.budgets[-1]

    def ask(self) -> Trial | None:
        """A fresh random configuration at the maximum budget (None once `max_trials` asked)."""
        if self.max_trials is not None and len(self.trials) >= self.max_trials:
            return None

        def is_new(v: npt.NDArray[np.float64]) -> bool:
            return config_key(vector_to_config(self.space, v)) not in self._asked

        while self._warm and not is_new(self._warm[0]):
            self._warm.pop(0)
        if self._warm:
            vector, origin = self._warm.pop(0), "warm_start"
        else:
            vector, new = draw_new(self.rng, self.dim, is_new)
            origin = "random" if new else "exhausted"  # exhausted: a finite space, all asked
        config = vector_to_config(self.space, vector)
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

    def incumbent(self, any_fidelity: bool = False) -> Best | None:
        """Best trial so far (all are at the maximum fidelity)."""
        del any_fidelity
        if not self.fitness:
            return None
        best = min(self.fitness.items(), key=lambda tf: (tf[1], tf[0]))
        return Best(self.trials[best[0]], best[1])
