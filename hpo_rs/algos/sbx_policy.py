"""A saved SBX policy: SB3's model file, re-evaluated and rendered on Gymnasium envs."""

from __future__ import annotations

import io
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import sbx

from hpo_rs.algos.sbx_trainer import POLICY_FORMAT, pool_size
from hpo_rs.envs import make_env
from hpo_rs.evaluation import O_GOAL_INFO_KEY, EpisodeBatch, evaluate_episodes
from hpo_rs.spec import RunSpec

ALGORITHMS: dict[str, Any] = {"ppo": sbx.PPO, "sac": sbx.SAC}


class SbxPolicy:
    """The selected actor of an SBX training, deterministic, on the training's own envs."""

    format = POLICY_FORMAT
    render_suffix = ".gif"

    def __init__(self, data: bytes, spec: RunSpec) -> None:
        self._spec = spec
        self._model = ALGORITHMS[spec.algo.name].load(io.BytesIO(data), device="cpu")

    def act(self, obs: npt.NDArray[Any]) -> npt.NDArray[Any]:
        """Deterministic actions of a batch of observations."""
        return np.asarray(self._model.predict(obs, deterministic=True)[0])

    def evaluate(self, seeds: tuple[int, ...]) -> EpisodeBatch:
        """Episodes on these reset seeds, on as many canonical envs as the training used."""
        envs = [make_env(self._spec.env, reward="canonical") for _ in range(pool_size(self._spec))]
        try:
            return evaluate_episodes(self.act, envs, seeds)
        finally:
            for env in envs:
                env.close()

    def render(
        self, seeds: tuple[int, ...], episodes: int, out: Path, fps: int, downsample: int
    ) -> EpisodeBatch:
        """The first episodes of the evaluation on `seeds`, every frame to a GIF; their scores.

        Frames come from `rgb_array` rendering, which needs no screen.
        """
        import imageio.v3 as iio

        env_spec = self._spec.env
        rendering = replace(env_spec, kwargs={**env_spec.kwargs, "render_mode": "rgb_array"})
        env = make_env(rendering, reward="canonical")
        frames, o_goal, returns, lengths = [], [], [], []
        try:
            for seed in seeds[:episodes]:
                obs, _ = env.reset(seed=int(seed))
                frames.append(env.render())
                total, steps, done, info = 0.0, 0, False, {}
                while not done:
                    obs, reward, terminated, truncated, info = env.step(
                        self.act(np.asarray(obs)[None])[0]
                    )
                    total, steps = total + float(reward), steps + 1
                    frames.append(env.render())
                    done = terminated or truncated
                o_goal.append(float(info[O_GOAL_INFO_KEY]))
                returns.append(total)
                lengths.append(steps)
        finally:
            env.close()
        pixels = np.stack(frames)[:, ::downsample, ::downsample]
        iio.imwrite(out, pixels, duration=1000 / fps, loop=0)
        return EpisodeBatch(np.asarray(o_goal), np.asarray(returns), np.asarray(lengths))
