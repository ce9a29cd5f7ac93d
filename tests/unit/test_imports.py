"""torch is for SBX jobs only: the sweep driver, `hpo_rs.run` and a Brax job never load it.

SB3 imports torch at its package's import; tracking once imported SB3's logger for every
job. Checked in a fresh interpreter through `sys.modules`.
"""

from __future__ import annotations

import subprocess
import sys

PROBE = (
    "import sys\n"
    "import hpo_rs.run, hpo_rs.tracking\n"
    "from hpo_rs.algos.registry import make_trainer\n"
    "make_trainer('brax')\n"
    "print('before', 'torch' in sys.modules, 'stable_baselines3' in sys.modules)\n"
    "make_trainer('sbx')\n"
    "print('after', 'torch' in sys.modules)\n"
)


def test_a_brax_job_and_the_run_module_load_no_torch_and_an_sbx_one_does():
    out = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=300, check=True
    )
    assert "before False False" in out.stdout, out.stdout + out.stderr[-2000:]
    assert "after True" in out.stdout  # the probe can see torch where it is loaded
