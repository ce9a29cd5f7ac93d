"""A saved rejax policy: the selected actor's parameters (flax's msgpack), on its gymnax env.

The actor is rebuilt as the training built it (`make_agent` of the record's run spec), the
file read into its shapes, and episodes run through the training's own rollout program.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import jax
import numpy as np
import numpy.typing as npt
from flax import serialization

from hpo_rs.algos.rejax_trainer import (
    POLICY_FORMAT,
    checkpoint_template,
    deterministic_action,
    episode_batch,
    make_agent,
    make_rollout,
    reset_keys,
)
from hpo_rs.envs import make_env
from hpo_rs.evaluation import EpisodeBatch
from hpo_rs.spec import RunSpec

DRAWN_BY_GYMNASIUM = (
    "Acrobot-v1",
    "CartPole-v1",
    "MountainCar-v0",
    "MountainCarContinuous-v0",
    "Pendulum-v1",
)
"""gymnax envs that are Gymnasium's classic-control envs, drawn by them (`render`)."""


class RejaxPolicy:
    """The selected policy of a rejax training, deterministic, on the canonical gymnax env."""

    format = POLICY_FORMAT
    render_suffix = ".gif"

    def __init__(self, data: bytes, spec: RunSpec) -> None:
        self._task = make_env(spec.env, reward="canonical")
        self._agent = make_agent(spec, self._task)
        self._checkpoint = serialization.from_bytes(checkpoint_template(self._agent), data)
        actor, agent = self._agent.actor, self._agent
        params, rms = self._checkpoint

        def act(obs: Any) -> Any:
            seen = agent.normalize_obs(rms, obs) if agent.normalize_observations else obs
            return actor.apply(params, seen, method=deterministic_action)

        self._act = jax.jit(act)

    def act(self, obs: npt.NDArray[Any]) -> npt.NDArray[Any]:
        """Deterministic actions of a batch of observations."""
        return np.asarray(self._act(obs))

    def evaluate(self, seeds: tuple[int, ...]) -> EpisodeBatch:
        """Episodes on these reset seeds, in the training's own jitted evaluation."""
        return episode_batch(
            make_rollout(self._agent, self._task)(self._checkpoint, reset_keys(seeds))
        )

    def render(
        self, seeds: tuple[int, ...], episodes: int, out: Path, fps: int, downsample: int
    ) -> EpisodeBatch:
        """The first episodes on `seeds`, every state drawn by Gymnasium's twin env, to a GIF.

        gymnax's classic-control envs are Gymnasium's, in JAX: each state is set on the
        Gymnasium env of the same id (gymnax's own state mapping) and drawn as `rgb_array`,
        which needs no screen. Other gymnax envs have no renderer here.

        Raises:
            PolicyError: for an env that is not one of those.
        """
        import imageio.v3 as iio
        from gymnax.visualize import vis_gym

        from hpo_rs.policies import PolicyError

        env_id = self._task.env.name
        if env_id not in DRAWN_BY_GYMNASIUM:
            raise PolicyError(
                f"gymnax env `{env_id}` has no renderer here; the ones drawn: "
                + ", ".join(DRAWN_BY_GYMNASIUM)
            )
        rollout = make_rollout(self._agent, self._task, keep_states=True)
        scores, states = rollout(self._checkpoint, reset_keys(seeds[:episodes]))
        batch = episode_batch(scores)
        drawer: Any = gym.make(env_id, render_mode="rgb_array")
        drawer.reset(seed=0)
        inner: Any = drawer.unwrapped
        vis_gym.set_gym_params(SimpleNamespace(env=inner), env_id, self._task.params.inner)
        frames: list[Any] = []
        try:
            for i in range(episodes):
                # the reset state, then the state after each step (the last one's kept where
                # the episode ended before the scan's horizon)
                for t in range(min(int(batch.length[i]) + 1, self._task.episode_steps)):
                    state = jax.tree.map(lambda x, i=i, t=t: x[i, t], states)
                    gym_state = vis_gym.get_gym_state(state, env_id)
                    if env_id == "Pendulum-v1":
                        inner.last_u = gym_state[-1]
                        gym_state = gym_state[:2]
                    inner.state = gym_state
                    frames.append(drawer.render())
        finally:
            drawer.close()
        pixels = np.stack(frames)[:, ::downsample, ::downsample]
        iio.imwrite(out, pixels, duration=1000 / fps, loop=0)
        return batch
