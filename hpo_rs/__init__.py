"""hpo-rs: combined optimisation of RL hyperparameters and reward shape."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def load_policy(job_dir: str | Path) -> Any:
    """A training's saved policy, observations -> actions (`hpo_rs.policies.load_policy`)."""
    from hpo_rs.policies import load_policy as load  # JAX and SBX: only when asked

    return load(job_dir)
