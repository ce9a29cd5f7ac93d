"""A saved Brax policy: upstream's own checkpoint, zipped into one file.

Brax writes a checkpoint as a folder: the parameters through orbax (no pickle) and the
network's constructor arguments as JSON (`brax.training.agents.{ppo,sac}.checkpoint`). We
write that folder for the selected parameters, zip it (one file, one checksum in the record)
and read it back with upstream's loaders, so the policy is rebuilt exactly as Brax builds it.
"""

from __future__ import annotations

import io
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import jax
import numpy as np
import numpy.typing as npt
from brax.io import html
from brax.training import checkpoint as brax_checkpoint
from brax.training.agents.ppo import checkpoint as ppo_checkpoint
from brax.training.agents.ppo import networks as ppo_networks
from brax.training.agents.sac import checkpoint as sac_checkpoint
from brax.training.agents.sac import networks as sac_networks

from hpo_rs.algos.brax_rollout import BraxRollouts
from hpo_rs.envs import make_env
from hpo_rs.evaluation import EpisodeBatch
from hpo_rs.spec import RunSpec

POLICY_FORMAT = "brax-checkpoint-zip"
"""The policy file: a zip of the folder `brax.training.agents.<algo>.checkpoint.save` writes."""

_AGENTS: dict[str, tuple[Any, Any, Any]] = {
    "ppo": (ppo_checkpoint, ppo_networks, ppo_networks.make_ppo_networks),
    "sac": (sac_checkpoint, sac_networks, sac_networks.make_sac_networks),
}


def network_config(algo: str, env: Any, normalize_observations: bool, factory: Any) -> Any:
    """Upstream's record of how the network was built (`<algo>.checkpoint.network_config`).

    brax 0.14's `save` writes a kernel initialiser left at its default (None) as null, which
    its `load_config` cannot read back; such entries are left out, so the factory's own
    default (None) applies on load.
    """
    config = _AGENTS[algo][0].network_config(
        observation_size=env.observation_size,
        action_size=env.action_size,
        normalize_observations=normalize_observations,
        network_factory=factory,
    )
    kwargs = config.network_factory_kwargs
    for key in [k for k in kwargs if k.endswith("_kernel_init_fn") and kwargs[k] is None]:
        del kwargs[key]
    return config


def save_checkpoint(algo: str, params: Any, config: Any, path: Path) -> str:
    """Write `params` as upstream's checkpoint folder, zipped to `path`; the format's name."""
    with tempfile.TemporaryDirectory(prefix="brax_policy_") as folder:
        _AGENTS[algo][0].save(folder, 0, params, config)
        root = Path(folder) / f"{0:012d}"  # upstream names the folder by the step
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            for file in sorted(root.rglob("*")):
                if file.is_file():
                    archive.write(file, file.relative_to(root).as_posix())
    return POLICY_FORMAT


class BraxPolicy:
    """The selected policy of a Brax training, deterministic, on the training's own env."""

    format = POLICY_FORMAT
    render_suffix = ".html"

    def __init__(self, data: bytes, spec: RunSpec) -> None:
        agent, networks, factory = _AGENTS[spec.algo.name]
        with tempfile.TemporaryDirectory(prefix="brax_policy_") as folder:
            zipfile.ZipFile(io.BytesIO(data)).extractall(folder)  # checksum checked before
            config = agent.load_config(folder)
            self._params = agent.load(folder)
        self._rollouts = BraxRollouts(spec, make_env(spec.env, reward="canonical"))
        make_policy = networks.make_inference_fn(brax_checkpoint.get_network(config, factory))
        self._rollouts.make_policy = make_policy
        self._policy = make_policy(self._params, deterministic=True)
        self._act = jax.jit(self._policy)

    def act(self, obs: npt.NDArray[Any]) -> npt.NDArray[Any]:
        """Deterministic actions of a batch of observations."""
        return np.asarray(self._act(obs, jax.random.PRNGKey(0))[0])

    def evaluate(self, seeds: tuple[int, ...]) -> EpisodeBatch:
        """Episodes on these reset seeds, in the training's own jitted evaluation."""
        return self._rollouts.rollout(self._params, seeds)

    def render(
        self, seeds: tuple[int, ...], episodes: int, out: Path, fps: int, downsample: int
    ) -> EpisodeBatch:
        """The first episodes of the evaluation on `seeds` as Brax's HTML viewer; their scores.

        `brax.io.html` needs no GL: the page draws the recorded states in the browser (its
        viewer script comes from a CDN). Frame rate and downsampling are the viewer's own.
        """
        del fps, downsample
        states, batch = self._rollouts.trajectories(self._params, seeds, episodes)
        out.write_text(html.render(self._rollouts.env.sys, states, colab=False))
        return batch
