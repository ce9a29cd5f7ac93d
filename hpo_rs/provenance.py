"""What every record carries of the code and the machine: versions, CPU kind, platform, git.

A result is reproducible only with these (the house rule: every record carries the resolved
config, the seeds and the package versions); `host_key` also names the per-CPU folder of
JAX's compilation cache (`hpo_rs.execution`).
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

VERSIONED_PACKAGES = (
    "hpo-rs",
    "sbx-rl",
    "stable-baselines3",
    "jax",
    "jaxlib",
    "flax",
    "gymnasium",
    "box2d",
    "numpy",
    "hydra-core",
    "omegaconf",
    "brax",
    "rejax",
    "gymnax",
    "mujoco",
    "robosuite",
)


def package_versions() -> dict[str, str | None]:
    """Installed versions of the packages a result depends on (None: not installed)."""
    versions: dict[str, str | None] = {}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def host_key(cpuinfo: str | None = None) -> str:
    """A name for this kind of CPU: the machine type and a digest of its feature flags.

    XLA:CPU compiles for the host's features, so a cache shared over a cluster's file system
    must not hand one node's programs to a node without those features (SIGILL).
    """
    if cpuinfo is None:
        path = Path("/proc/cpuinfo")
        cpuinfo = path.read_text() if path.is_file() else platform.processor()
    flags = next((line for line in cpuinfo.splitlines() if line.startswith("flags")), cpuinfo)
    digest = hashlib.sha256(" ".join(sorted(flags.split())).encode()).hexdigest()[:12]
    return f"{platform.machine()}-{digest}"


def cpu_model() -> str:
    """The CPU's model name (`/proc/cpuinfo`), or what the platform says elsewhere."""
    path = Path("/proc/cpuinfo")
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def platform_facts() -> dict[str, Any]:
    """What a training's numbers depend on beside the code and the packages.

    The same training on the same machine is exactly reproducible; on another CPU XLA
    compiles other code (instruction sets, vector widths) and float results may differ. So the
    record names the CPU, its feature digest (`host_key`), the XLA flags in force (the
    instruction-set cap among them), the threads this process may use, Python and the OS.
    """
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    return {
        "cpu": cpu_model(),
        "cpu_features": host_key(),
        "cpu_count": os.cpu_count(),
        "threads_available": len(affinity) if affinity is not None else os.cpu_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "jax_platforms": os.environ.get("JAX_PLATFORMS", ""),
        "python": platform.python_version(),
        "os": platform.platform(),
    }


def git_revision() -> str | None:
    """The code's git commit (with `-dirty` for uncommitted changes), or None outside git."""
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return f"{sha}-dirty" if dirty else sha
