"""The OmegaConf resolvers the config files call (`${hpo_rs.<name>:}`), registered in one place.

Each is defined with the layer it serves: the sweeper's inputs (`hpo_rs.sweep_inputs`), a
cluster job's resources (`hpo_rs.job_resources`), a landscape's grid
(`hpo_rs.landscape_grid`). Registered on import of `hpo_rs.run` (before Hydra composes
anything). `LAYER_KEYS`: the top-level config keys those layers own, which a training ignores.
"""

from __future__ import annotations

import os
import re

from omegaconf import OmegaConf

from hpo_rs import job_resources, landscape_grid, sweep_inputs

LAYER_KEYS = sweep_inputs.KEYS | job_resources.KEYS | landscape_grid.KEYS


def env_name(env_id: str) -> str:
    """A generic env's name from its id: lower case, `_` for anything but letters and digits.

    `Hopper-v5` -> `hopper_v5`: a folder name and a key of the per-(env, algo) mappings
    (`budget.step_scale`, `job_resources`) that Hydra's override grammar accepts.
    """
    return re.sub(r"[^0-9a-z]+", "_", env_id.lower()).strip("_")


def register() -> None:
    """Register the resolvers once (idempotent)."""
    for name, fn in (
        ("hpo_rs.max_steps", sweep_inputs.max_steps),
        ("hpo_rs.rollout_quantum", sweep_inputs.rollout_quantum),
        ("hpo_rs.sweep_seeds", sweep_inputs.sweep_seeds),
        ("hpo_rs.sweep_brackets", sweep_inputs.sweep_brackets),
        ("hpo_rs.search_params", sweep_inputs.search_params),
        ("hpo_rs.random_weights", sweep_inputs.random_weights),
        ("hpo_rs.pack_static", sweep_inputs.pack_static),
        ("hpo_rs.job_minutes", job_resources.job_minutes),
        ("hpo_rs.job_cpus", job_resources.job_cpus),
        ("hpo_rs.landscape_axis", landscape_grid.landscape_axis),
        ("hpo_rs.cpu_count", lambda: os.cpu_count() or 1),
        ("hpo_rs.env_name", env_name),
    ):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)
