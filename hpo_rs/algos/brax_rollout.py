"""Brax episodes of a deterministic policy: the evaluation's jitted batch, and one at a time.

Both the training's evaluations and a saved policy's (`hpo_rs.algos.brax_policy`) go through
`BraxRollouts`, so a re-evaluation runs the very program the training ran.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import numpy as np
from brax.envs.wrappers.training import EvalWrapper, wrap
from brax.training import acting

from hpo_rs.evaluation import EpisodeBatch
from hpo_rs.spec import RunSpec

EpisodeFn = Callable[[Any, Any], tuple[Any, Any, Any]]


def make_episode_evaluator(
    env: Any, make_policy: Callable[..., Any], n_episodes: int, episode_length: int, metric: str
) -> EpisodeFn:
    """A jitted (params, key) -> per-episode (o_goal, default return, length) on `env`.

    All episodes run in parallel (Brax's training wrappers and `EvalWrapper`, which sums every
    logged metric over each episode until it ends); deterministic actions. Episode i starts
    from the i-th of `jax.random.split(key, n_episodes)`.
    """
    eval_env = EvalWrapper(wrap(env, episode_length=episode_length))

    @jax.jit
    def run(params: Any, key: Any) -> tuple[Any, Any, Any]:
        state = eval_env.reset(jax.random.split(key, n_episodes))
        policy = make_policy(params, deterministic=True)
        state, _ = acting.generate_unroll(eval_env, state, policy, key, episode_length)
        metrics = state.info["eval_metrics"]
        return (
            metrics.episode_metrics[metric],
            metrics.episode_metrics["reward"],
            metrics.episode_steps,
        )

    return run


class BraxRollouts:
    """Episodes of `make_policy(params)` on the canonical env, one compilation per count.

    The reset keys come from the first seed (Brax runs all episodes of a batch in parallel).
    """

    def __init__(self, spec: RunSpec, canonical_env: Any) -> None:
        self._spec = spec
        self.env = canonical_env
        self.metric = str(spec.env.options["o_goal_metric"])
        self._runs: dict[int, EpisodeFn] = {}
        self.make_policy: Callable[..., Any] | None = None

    def rollout(self, params: Any, seeds: tuple[int, ...]) -> EpisodeBatch:
        """`len(seeds)` episodes of the deterministic policy, reset keys from `seeds[0]`."""
        assert self.make_policy is not None, "no policy recorded yet"
        n = len(seeds)
        if n not in self._runs:
            self._runs[n] = make_episode_evaluator(
                self.env, self.make_policy, n, self._spec.env.episode_steps, self.metric
            )
        o_goal, returns, lengths = jax.device_get(
            self._runs[n](params, jax.random.PRNGKey(seeds[0]))
        )
        return EpisodeBatch(
            o_goal=np.asarray(o_goal, dtype=np.float64),
            default_return=np.asarray(returns, dtype=np.float64),
            length=np.asarray(lengths).astype(np.int64),
        )

    def trajectories(
        self, params: Any, seeds: tuple[int, ...], episodes: int
    ) -> tuple[list[Any], EpisodeBatch]:
        """The physics states of the first `episodes` episodes of `rollout(params, seeds)`.

        The same batch from the same reset keys, stepped as `acting.generate_unroll` steps it,
        but a program that also returns the states: XLA fuses it differently, the float32
        results differ in the last bits, and contact dynamics can amplify that within tens of
        steps. So the scores returned are those of the episodes shown, which can differ from
        the evaluation's (`rollout` reproduces those exactly). Returns the states in order,
        episode after episode (for `brax.io.html`), and the shown episodes' scores.
        """
        assert self.make_policy is not None, "no policy recorded yet"
        make_policy, n, length = self.make_policy, len(seeds), self._spec.env.episode_steps
        eval_env = EvalWrapper(wrap(self.env, episode_length=length))

        def first(state: Any) -> Any:
            return jax.tree.map(lambda a: a[:episodes], state.pipeline_state)

        @jax.jit
        def run(params: Any, key: Any) -> tuple[Any, Any, Any]:
            state = eval_env.reset(jax.random.split(key, n))
            policy = make_policy(params, deterministic=True)

            def step(carry: tuple[Any, Any], _: Any) -> tuple[tuple[Any, Any], Any]:
                state, current_key = carry
                current_key, next_key = jax.random.split(current_key)
                nstate, _ = acting.actor_step(eval_env, state, policy, current_key)
                return (nstate, next_key), first(nstate)

            (final, _), states = jax.lax.scan(step, (state, key), (), length=length)
            return first(state), states, final.info["eval_metrics"]

        start, states, metrics = jax.device_get(run(params, jax.random.PRNGKey(seeds[0])))
        lengths = np.asarray(metrics.episode_steps)[:episodes].astype(np.int64)
        shown = []
        for i, steps in enumerate(lengths):
            shown.append(jax.tree.map(lambda a, i=i: a[i], start))
            shown.extend(jax.tree.map(lambda a, i=i, t=t: a[t, i], states) for t in range(steps))
        batch = EpisodeBatch(
            o_goal=np.asarray(metrics.episode_metrics[self.metric], dtype=np.float64)[:episodes],
            default_return=np.asarray(metrics.episode_metrics["reward"], dtype=np.float64)[
                :episodes
            ],
            length=lengths,
        )
        return shown, batch
