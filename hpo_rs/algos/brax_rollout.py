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

EpisodeFn = Callable[[Any, Any], Any]


def make_episode_evaluator(
    env: Any,
    make_policy: Callable[..., Any],
    n_episodes: int,
    episode_length: int,
    metric: str,
    *,
    states_of: int = 0,
) -> EpisodeFn:
    """A jitted (params, key) -> per-episode (o_goal, default return, length) on `env`.

    All episodes run in parallel (Brax's training wrappers and `EvalWrapper`, which sums every
    logged metric over each episode until it ends); deterministic actions. Episode i starts
    from the i-th of `jax.random.split(key, n_episodes)`. With `states_of=k` the program also
    returns the physics states of the first k episodes, (scores, first states, states per
    step), stepped as `acting.generate_unroll` steps them; it is another program, which XLA
    fuses differently (see `BraxRollouts.trajectories`).
    """
    eval_env = EvalWrapper(wrap(env, episode_length=episode_length))

    def scores(final: Any) -> tuple[Any, Any, Any]:
        metrics = final.info["eval_metrics"]
        return (
            metrics.episode_metrics[metric],
            metrics.episode_metrics["reward"],
            metrics.episode_steps,
        )

    def first(state: Any) -> Any:
        return jax.tree.map(lambda a: a[:states_of], state.pipeline_state)

    @jax.jit
    def run(params: Any, key: Any) -> Any:
        state = eval_env.reset(jax.random.split(key, n_episodes))
        policy = make_policy(params, deterministic=True)
        if not states_of:
            final, _ = acting.generate_unroll(eval_env, state, policy, key, episode_length)
            return scores(final)

        def step(carry: tuple[Any, Any], _: Any) -> tuple[tuple[Any, Any], Any]:
            state, current_key = carry
            current_key, next_key = jax.random.split(current_key)
            nstate, _ = acting.actor_step(eval_env, state, policy, current_key)
            return (nstate, next_key), first(nstate)

        (final, _), states = jax.lax.scan(step, (state, key), (), length=episode_length)
        return scores(final), first(state), states

    return run


def _batch(o_goal: Any, returns: Any, lengths: Any) -> EpisodeBatch:
    return EpisodeBatch(
        o_goal=np.asarray(o_goal, dtype=np.float64),
        default_return=np.asarray(returns, dtype=np.float64),
        length=np.asarray(lengths).astype(np.int64),
    )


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

    def _evaluator(self, n: int, states_of: int = 0) -> EpisodeFn:
        assert self.make_policy is not None, "no policy recorded yet"
        return make_episode_evaluator(
            self.env,
            self.make_policy,
            n,
            self._spec.env.episode_steps,
            self.metric,
            states_of=states_of,
        )

    def rollout(self, params: Any, seeds: tuple[int, ...]) -> EpisodeBatch:
        """`len(seeds)` episodes of the deterministic policy, reset keys from `seeds[0]`."""
        n = len(seeds)
        if n not in self._runs:
            self._runs[n] = self._evaluator(n)
        return _batch(*jax.device_get(self._runs[n](params, jax.random.PRNGKey(seeds[0]))))

    def trajectories(
        self, params: Any, seeds: tuple[int, ...], episodes: int
    ) -> tuple[list[Any], EpisodeBatch]:
        """The physics states of the first `episodes` episodes of `rollout(params, seeds)`.

        The same batch from the same reset keys, but a program that also returns the states:
        XLA fuses it differently, the float32 results differ in the last bits, and contact
        dynamics can amplify that within tens of steps. So the scores returned are those of the
        episodes shown, which can differ from the evaluation's (`rollout` reproduces those
        exactly). Returns the states in order, episode after episode (for `brax.io.html`), and
        the shown episodes' scores.
        """
        run = self._evaluator(len(seeds), states_of=episodes)
        scores, start, states = jax.device_get(run(params, jax.random.PRNGKey(seeds[0])))
        batch = _batch(*(np.asarray(a)[:episodes] for a in scores))
        shown = []
        for i, steps in enumerate(batch.length):
            shown.append(jax.tree.map(lambda a, i=i: a[i], start))
            shown.extend(jax.tree.map(lambda a, i=i, t=t: a[t, i], states) for t in range(steps))
        return shown, batch
