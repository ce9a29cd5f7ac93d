"""The Brax reward-recomposition wrapper (a module of its own: importing it imports Brax)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from brax.envs.base import Wrapper

from hpo_rs.envs.reward_terms import weight_deltas


class ReweightedReward(Wrapper):  # type: ignore[misc]
    """Replaces the reward by `sum_k weights[k] * state.metrics[terms[k]]`.

    Terms are summed in the weights' order; with the config's order (forward, healthy,
    control) and the upstream weights this is the upstream reward's own arithmetic. With
    `base` (discovered terms, `hpo_rs.envs.reward_terms`) the reward is corrected instead:
    `reward + sum_k (w_k - base_k) * metric_k`, the upstream reward itself at the base weights.
    """

    def __init__(
        self,
        env: Any,
        terms: Mapping[str, str],
        weights: Mapping[str, float],
        base: Mapping[str, float] | None = None,
    ) -> None:
        super().__init__(env)
        self._terms = tuple((terms[k], float(w)) for k, w in weights.items())
        self._deltas = (
            None
            if base is None
            else tuple((terms[k], d) for k, d in weight_deltas(weights, base).items())
        )

    def step(self, state: Any, action: Any) -> Any:
        """Step upstream, then recompose (or correct) its reward from the logged terms."""
        state = self.env.step(state, action)
        if self._deltas is not None:
            reward = state.reward
            for metric, delta in self._deltas:
                reward = reward + delta * state.metrics[metric]
            return state.replace(reward=reward)
        metric, weight = self._terms[0]
        reward = weight * state.metrics[metric]
        for metric, weight in self._terms[1:]:
            reward = reward + weight * state.metrics[metric]
        return state.replace(reward=reward)


class ScaledReward(Wrapper):  # type: ignore[misc]
    """Multiplies the reward by alpha (`env.reward.scale`), as Gymnasium's `TransformReward`."""

    def __init__(self, env: Any, scale: float) -> None:
        super().__init__(env)
        self._scale = float(scale)

    def step(self, state: Any, action: Any) -> Any:
        """Step, then scale the reward."""
        state = self.env.step(state, action)
        return state.replace(reward=self._scale * state.reward)
