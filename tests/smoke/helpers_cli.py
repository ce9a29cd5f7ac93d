"""`python -m hpo_rs` as a user runs it, for the command-line tests (not a test module)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

USER_TERMS_DIR = Path(__file__).resolve().parents[1] / "unit"
"""tests/unit/user_terms.py and jax_terms.py: terms functions as a user's own package."""


def hpo_rs(
    tmp_path: Path, *args: str, timeout: int = 900, cache: bool = True, probe: bool = False
) -> subprocess.CompletedProcess[str]:
    """`python -m hpo_rs <args>` in `tmp_path`, its compilation cache there too (`cache`:
    a training or sweep, whose config takes it; `play` takes no config). `probe`: JAX looks
    for its backends and logs as in a user's fresh shell (else it is told `JAX_PLATFORMS=cpu`);
    this test process's own JAX settings (`TF_CPP_MIN_LOG_LEVEL`, set by in-process
    checks) are not passed on."""
    fresh = ("JAX_PLATFORMS", "TF_CPP_MIN_LOG_LEVEL")
    env = {
        **{k: v for k, v in os.environ.items() if not (probe and k in fresh)},
        **({} if probe else {"JAX_PLATFORMS": "cpu"}),
        "HYDRA_FULL_ERROR": "1",
        # the jobs import the user's terms module as a user's own package would be imported
        "PYTHONPATH": os.pathsep.join(
            filter(None, [str(USER_TERMS_DIR), os.environ.get("PYTHONPATH")])
        ),
    }
    return subprocess.run(
        [sys.executable, "-m", "hpo_rs", *args]
        + ([f"compilation_cache_dir={tmp_path / 'jax'}"] if cache else []),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )
