"""The README's main commands end to end, as a user types them: real subprocesses, real files.

`make demo` is `python -m launchers.demo`; it runs here at a tiny budget (one bracket, a few
thousand steps) through the same code as the real one: the sweep, the baseline, the verdict,
the figure and both policies. The campaign's simulation runs as the README gives it. Both
read what the sweep wrote in another process, where none of hpo-rs's resolvers is
registered: the case the in-process tests cannot see.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "JAX_PLATFORMS": "cpu", "MPLBACKEND": "Agg"}
# the demo's budget, scaled down: rungs of 2,048 and 4,096 steps in one bracket
TINY_DEMO = [
    "++budget.step_scale.ppo=0.005",
    "hydra.sweeper.limits.brackets=1",
    "budget.eval_episodes=2",
    "budget.final_eval_episodes=4",
]


def _python(*args: str) -> subprocess.CompletedProcess[str]:
    """`python <args>` from the repository root, as a user runs the README's commands."""
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, env=ENV, timeout=900
    )


@pytest.mark.slow
# `make demo-lunarlander` runs this same code on another task (`DEMOS`, composed and checked in
# tests/unit/test_demo.py); one real run of the main demo covers the path
@pytest.mark.parametrize("demo", ["mountaincar"])
def test_the_demo_ends_with_its_verdict_figure_and_both_policies(tmp_path, demo):
    demo_args = ["--env", demo, "--seed", "7", "--out", str(tmp_path)]
    done = _python("-m", "launchers.demo", *demo_args, *TINY_DEMO)
    assert done.returncode == 0, done.stderr[-4000:]
    out = done.stdout
    direction = "maximize" if demo == "mountaincar" else "minimize"
    assert re.search(rf"^incumbent \S+ vs baseline \S+ \({direction}\)$", out, re.M), out
    assert re.search(r"^  per seed \[7\]: incumbent \[\S+\], baseline \[\S+\]", out, re.M), out
    assert re.search(r"^  the incumbent is (better|worse|not distinguishable)", out, re.M), out
    figure = re.search(r"^  figure: (\S+)$", out, re.M)
    assert figure and Path(figure[1]).is_file(), out
    for name in ("incumbent", "baseline"):
        policy = re.search(rf"^  {name}'s policy: (\S+); watch it: .* -m hpo_rs play ", out, re.M)
        assert policy and Path(policy[1]).is_file(), out
    baseline = next(tmp_path.glob("*_seed7")) / "baseline" / "seed_7" / "run_record.json"
    assert baseline.is_file()  # trained on the sweep's own seed


@pytest.mark.slow
def test_a_demo_sweep_without_an_incumbent_says_so_and_trains_no_baseline(tmp_path):
    # two trials, both at the lowest rung: nothing at the full budget the incumbent rule needs
    demo_args = ["--seed", "7", "--out", str(tmp_path)]
    done = _python(
        "-m", "launchers.demo", *demo_args, *TINY_DEMO, "hydra.sweeper.limits.n_trials=2"
    )
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert re.fullmatch(
        r"demo: the sweep in \S+ ended without an incumbent .*trials\.jsonl.*", last
    )
    sweep = next(tmp_path.glob("*_seed7"))
    assert len((sweep / "trials.jsonl").read_text().splitlines()) == 2  # the sweep's, kept
    assert not (sweep / "baseline").exists()


@pytest.mark.slow
def test_the_campaign_simulation_runs_as_the_readme_gives_it(tmp_path):
    simulate = ["--dry-run", "--simulate", "cpu=4", "--out", str(tmp_path / "campaign")]
    done = _python("-m", "launchers.campaign", "--preset", "smoke", *simulate)
    assert done.returncode == 0, done.stderr[-4000:]
    rows = re.findall(r"^  (\S+)\s+(sweep\s+\d+\.\d h)?\s*evaluations", done.stdout, re.M)
    assert any(sweep for _, sweep in rows), done.stdout  # the optimised cell's simulated sweep
    makespan = re.search(
        r"^makespan (\d+\.?\d*) h \(lower bound (\d+\.?\d*) h\)", done.stdout, re.M
    )
    assert makespan and 0 < float(makespan[2]) <= float(makespan[1]), done.stdout
