"""A tiny Hydra task for sweeper tests: a deterministic synthetic objective, with failure knobs."""

from __future__ import annotations

import math
import os
import random
import signal
import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig


def branin(x: float, y: float) -> float:
    """Branin-Hoo; minimum 0.397887 at (pi, 2.275) and two more."""
    return (
        (y - 5.1 / (4 * math.pi**2) * x**2 + 5 / math.pi * x - 6) ** 2
        + 10 * (1 - 1 / (8 * math.pi)) * math.cos(x)
        + 10
    )


def check(cfg: DictConfig) -> None:
    """The task's own config check (`hydra.sweeper.validate_task=app:check`)."""
    if cfg.reject is not None:
        raise ValueError(f"`reject` is {cfg.reject!r}; this task accepts only null")


def train_pack(members: list[tuple[DictConfig, DictConfig]]) -> list[float | Exception]:
    """The pack function (`hydra.sweeper.pack.function=app:train_pack`): each member as `main`
    would run it, one after the other in this job; a failing member fails alone."""
    values: list[float | Exception] = []
    for cfg, hydra_cfg in members:
        Path(hydra_cfg.runtime.output_dir, "packed.txt").write_text(str(os.getpid()))
        try:
            values.append(objective(cfg, hydra_cfg.job.num))
        except Exception as err:  # noqa: BLE001 - the member's own failure, as a job's
            values.append(err)
    return values


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> float:
    Path(HydraConfig.get().runtime.output_dir, "pid.txt").write_text(str(os.getpid()))
    return objective(cfg, HydraConfig.get().job.num)


def objective(cfg: DictConfig, job: int) -> float:
    """The task's value for job number `job` (its failure knobs included)."""
    if cfg.mode != "b" and cfg.z != 0.0:
        raise ValueError(f"z={cfg.z} reached a job with mode {cfg.mode}: it is inactive there")
    if job in cfg.fail_jobs:
        raise RuntimeError(f"injected failure in job {job}")
    if cfg.fail_above is not None and cfg.x > cfg.fail_above:
        raise ValueError(f"x={cfg.x} above {cfg.fail_above}")
    if job in cfg.hang_jobs:  # a job that never finishes: for cancel and time-limit tests
        marker = Path(cfg.hang_marker_dir) / f"hang_{job}.id"
        marker.write_text(os.environ.get("SLURM_JOB_ID", str(os.getpid())))
        time.sleep(3600)
    if job in cfg.die_jobs:
        os.kill(os.getpid(), signal.SIGKILL)
    if job in cfg.nan_jobs:
        return float("nan")
    # budget-proportional duration with seeded lognormal noise (a straggler workload)
    noise = random.Random(f"{cfg.x}|{cfg.y}|{cfg.seed}|{cfg.budget}").lognormvariate(
        0.0, cfg.sleep_noise
    )
    time.sleep(cfg.sleep_per_budget * cfg.budget * noise)
    # fidelity: a budget-dependent bias; seeds: a small deterministic offset
    value = branin(cfg.x, cfg.y) + 30.0 / cfg.budget + 0.01 * cfg.seed
    return -value if cfg.maximize else value


if __name__ == "__main__":
    main()
