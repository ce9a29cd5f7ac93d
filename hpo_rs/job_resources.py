"""What one training job asks a cluster for (resolvers `hpo_rs.job_minutes`, `hpo_rs.job_cpus`).

`job_resources` (conf/config.yaml) is this layer's top-level key: a training ignores it.
"""

from __future__ import annotations

import math

from omegaconf import DictConfig, OmegaConf

from hpo_rs.budget import most_specific
from hpo_rs.sweep_inputs import max_steps

KEYS = frozenset({"job_resources"})  # top-level keys of this layer


def job_minutes(*, _root_: DictConfig) -> int:
    """A cluster job's time limit: start-up plus the expected training time, with a margin.

    The job's longest training is the sweep's full budget, times the seeds it trains in one
    job when `hydra.sweeper.seeds.mode` is `all`, times the trials of a packed job
    (`hydra.sweeper.pack.size`): as if trained one after the other, an upper bound for a
    pack that trains in one vmapped program.
    """
    resources = _root_.job_resources
    env, algo = str(_root_.env.name), str(_root_.algo.name)
    _, steps_per_s = most_specific(resources.steps_per_s, "job_resources.steps_per_s", env, algo)
    trainings = 1
    if OmegaConf.select(_root_, "hydra.sweeper.seeds.mode", default="per_seed") == "all":
        trainings = len(OmegaConf.select(_root_, "hydra.sweeper.seeds.values", default=[0]))
    trainings *= int(OmegaConf.select(_root_, "hydra.sweeper.pack.size", default=1))
    seconds = float(resources.safety_factor) * trainings * max_steps(_root_=_root_)
    seconds /= float(steps_per_s)
    return math.ceil(float(resources.startup_min) + seconds / 60)


def job_cpus(*, _root_: DictConfig) -> int:
    """CPUs of a cluster job for (env, algo): env processes, learner, compilation."""
    env, algo = str(_root_.env.name), str(_root_.algo.name)
    return int(most_specific(_root_.job_resources.cpus, "job_resources.cpus", env, algo)[1])
