"""The suite's teeth: break one behaviour at a time and show that a test fails (`make mutation-check`).

Each break replaces one exact snippet of the source in place, runs the tests that guard it
(`pytest -x -q`), and restores the file whatever happens. A break whose tests still pass is
reported as SURVIVED, and the script exits 1. Not part of `make test` (it reruns test files
once per break); run it after changing the sweeper or the analysis.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = "launchers/hydra_plugins/hpo_rs_sweeper"


@dataclass(frozen=True)
class Break:
    name: str
    path: str
    original: str
    broken: str
    tests: tuple[str, ...]


BREAKS = [
    Break(
        "DE mutation returns a uniform vector",
        f"{PLUGIN}/_variation.py",
        "return np.asarray(a + self.mutation_factor * (b - c))",
        "return self.rng.random(self.dim)",
        ("tests/plugin/test_units.py",),
    ),
    Break(
        "DE mutation ignores the difference vector",
        f"{PLUGIN}/_variation.py",
        "return np.asarray(a + self.mutation_factor * (b - c))",
        "return np.asarray(a + 0.0 * (b - c))",
        ("tests/plugin/test_units.py",),
    ),
    Break(
        "the sign flip (maximisation negated nowhere)",
        f"{PLUGIN}/config.py",
        'return 1.0 if self.direction == "minimize" else -1.0',
        "return 1.0",
        ("tests/plugin/test_loop.py",),
    ),
    Break(
        "the failure value is the best value, not the worst",
        f"{PLUGIN}/_state.py",
        "worse = max if self.sign > 0 else min",
        "worse = min if self.sign > 0 else max",
        ("tests/plugin/test_loop.py",),
    ),
    Break(
        "seed aggregation takes the first seed",
        f"{PLUGIN}/_policy.py",
        "mean = float(np.mean(values))",
        "mean = float(values[0])",
        ("tests/plugin/test_loop.py",),
    ),
    Break(
        "rung rounding ignores the quantum",
        f"{PLUGIN}/_fidelity.py",
        "rounded = max(quantum, round(nominal / quantum) * quantum)",
        "rounded = max(1, round(nominal))",
        ("tests/plugin/test_units.py",),
    ),
    Break(
        "bold marks only the best cell",
        "analysis/tables.py",
        'column["bold"] = column["best"] | (column["p_value"] >= SIGNIFICANCE)',
        'column["bold"] = column["best"]',
        ("tests/analysis",),
    ),
    Break(
        "cancel events are not replayed",
        f"{PLUGIN}/_state.py",
        "state = self.pending.pop(event.trial_id, None)",
        "state = None",
        ("tests/plugin/test_loop.py",),
    ),
    Break(
        "a torn journal tail is not truncated before appending",
        f"{PLUGIN}/_events.py",
        "            if repair:\n                with self.path.open",
        "            if False:\n                with self.path.open",
        ("tests/plugin/test_loop.py",),
    ),
    Break(
        "Brax gets the nominal budget (overshoots by up to one unit per evaluation epoch)",
        "hpo_rs/algos/brax_trainer.py",
        "    return prefill + units * unit, evals",
        "    return budget, wanted",
        ("tests/unit/test_brax_env.py",),
    ),
    Break(
        "own-rung mutations take the rung below's parents",
        f"{PLUGIN}/_optimizer.py",
        "source, n = self.population[rung], self.capacity[rung]",
        "source, n = self.population[bracket.rungs[k - 1]], bracket.sizes[k]",
        ("tests/plugin/test_units.py",),
    ),
    Break(
        "the higher-rung kinds ignore their wins",
        f"{PLUGIN}/_kinds.py",
        "rate = {kind: (sum(wins) + 1) / (len(wins) + 2) for kind, wins in self.wins[rung].items()}",
        "rate = {kind: 1.0 for kind in self.wins[rung]}",
        ("tests/plugin/test_units.py",),
    ),
    Break(
        "duplicates are not avoided",
        f"{PLUGIN}/_optimizer.py",
        "return (rung, config_key(vector_to_config(self.space, vector))) not in self._asked",
        "return True",
        ("tests/plugin/test_units.py",),
    ),
]


def run(item: Break) -> bool:
    """True when a test caught the break."""
    path = ROOT / item.path
    text = path.read_text()
    if text.count(item.original) != 1:
        raise SystemExit(f"{item.path}: the snippet of {item.name!r} is gone; update this script")
    try:
        path.write_text(text.replace(item.original, item.broken))
        result = subprocess.run(
            [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *item.tests],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
    finally:
        path.write_text(text)
    failed = [line for line in result.stdout.splitlines() if line.startswith("FAILED")]
    verdict = "caught by " + failed[0].removeprefix("FAILED ") if failed else "SURVIVED"
    print(f"{item.name}: {verdict}", flush=True)
    return bool(failed)


def main() -> None:
    caught = [run(item) for item in BREAKS]
    print(f"{sum(caught)} of {len(caught)} breaks caught")
    sys.exit(0 if all(caught) else 1)


if __name__ == "__main__":
    main()
