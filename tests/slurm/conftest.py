"""The `slurm` tests need a reachable SLURM cluster; `launchers/slurm_cluster.sh start` makes one.

They find it through SLURM_CONF, or the script's default state folder, and skip (saying why)
when neither answers, or fail where HPO_RS_REQUIRE_SLURM=1 (`.ci/run` sets it once the cluster
it starts before `make test` answers).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "launchers" / "slurm_cluster.sh"


def _cluster_conf() -> str:
    if os.environ.get("SLURM_CONF"):
        return os.environ["SLURM_CONF"]
    out = subprocess.run([str(SCRIPT), "conf"], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def _unavailable(reason: str) -> None:
    """Skip, saying why; fail instead where a cluster was promised (HPO_RS_REQUIRE_SLURM=1)."""
    if os.environ.get("HPO_RS_REQUIRE_SLURM") == "1":
        pytest.fail(f"HPO_RS_REQUIRE_SLURM=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def slurm_env() -> dict[str, str]:
    """The environment (SLURM_CONF set) under which `sbatch` reaches a live cluster."""
    if shutil.which("sbatch") is None:
        _unavailable("no SLURM client (sbatch); `launchers/slurm_cluster.sh start` installs one")
    conf = _cluster_conf()
    if not Path(conf).is_file():
        _unavailable(f"no SLURM cluster: {conf} is missing; run `launchers/slurm_cluster.sh start`")
    env = {**os.environ, "SLURM_CONF": conf}
    probe = subprocess.run(
        ["sinfo", "-h", "-o", "%t"], env=env, capture_output=True, text=True, timeout=30
    )
    states = probe.stdout.split()
    if probe.returncode != 0 or not any(s in ("idle", "mix", "alloc") for s in states):
        _unavailable(f"the SLURM cluster of {conf} does not answer: {probe.stderr.strip()[:200]}")
    return env


def sacct(env: dict[str, str], job_ids: list[str], fields: list[str]) -> dict[str, list[str]]:
    """SLURM's accounting `fields` of each job (the allocation, not its steps)."""
    out = subprocess.run(
        ["sacct", "-n", "-P", "-X", "-o", ",".join(["JobID", *fields]), "-j", ",".join(job_ids)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    rows = (line.split("|") for line in out.stdout.splitlines() if line)
    return {row[0]: row[1:] for row in rows}


def sacct_states(env: dict[str, str], job_ids: list[str]) -> dict[str, str]:
    """SLURM's accounting state of each job."""
    return {job: state for job, (state,) in sacct(env, job_ids, ["State"]).items()}


def sacct_windows(env: dict[str, str], job_ids: list[str]) -> dict[str, tuple[str, str]]:
    """SLURM's start and end time of each job (ISO strings, which sort as times)."""
    return {
        job: (start, end) for job, (start, end) in sacct(env, job_ids, ["Start", "End"]).items()
    }
