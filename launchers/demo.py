"""`make demo`: the paper's method in minutes, and whether it beat the baseline.

One DEHB bracket of LunarLander PPO over hyperparameters and reward weights together
(`search=combined`, smoke budget: 90k steps at the full rung) through `python -m hpo_rs -m`,
then the baseline trained at the same full budget on the same seeds, then one line:
`incumbent <value> vs baseline <value> (<direction>)`, with the per-seed values and where
everything is. It composes command lines and reads the files the sweeper and the task write;
it imports neither.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parent.parent
TASK = ["env=lunarlander", "algo=ppo", "budget=smoke"]


def _run(args: list[str]) -> None:
    done = subprocess.run([sys.executable, "-m", "hpo_rs", *args], cwd=ROOT)
    if done.returncode != 0:
        raise SystemExit(f"demo: `python -m hpo_rs {' '.join(args)}` failed ({done.returncode})")


def _incumbent(sweep: Path) -> tuple[float, list[float], str]:
    """The sweep's full-budget incumbent: value, per-seed values, direction."""
    results: Any = OmegaConf.to_container(OmegaConf.load(sweep / "optimization_results.yaml"))
    trials = [json.loads(x) for x in (sweep / "trials.jsonl").read_text().splitlines()]
    best = next(t for t in trials if t["trial_id"] == results["trial_id"])
    return float(results["best_value"]), [float(v) for v in best["seed_values"]], best["direction"]


def main(argv: list[str] | None = None) -> int:
    """Sweep, baseline, verdict."""
    parser = argparse.ArgumentParser(prog="python -m launchers.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    args = parser.parse_args(argv)
    out = (ROOT / args.out).resolve() if not args.out.is_absolute() else args.out
    sweep = out / time.strftime("%Y-%m-%d_%H-%M-%S")
    _run([*TASK, f"hydra.sweep.dir={sweep}", "-m"])
    seeds = OmegaConf.load(sweep / "multirun.yaml").hydra.sweeper.seeds["values"]
    baseline = []
    for seed in seeds:  # the baseline at the full budget, on the sweep's own seeds
        run_dir = sweep / "baseline" / f"seed_{seed}"
        _run([*TASK, f"seed={seed}", f"hydra.run.dir={run_dir}"])
        record = json.loads((run_dir / "run_record.json").read_text())
        baseline.append(float(record["objective_value"]))
    value, per_seed, direction = _incumbent(sweep)
    base = sum(baseline) / len(baseline)
    better = value < base if direction == "minimize" else value > base
    sys.stdout.write(
        f"incumbent {value:.4g} vs baseline {base:.4g} ({direction})\n"
        f"  per seed {seeds}: incumbent {[round(v, 4) for v in per_seed]}, baseline "
        f"{[round(v, 4) for v in baseline]}; the incumbent is "
        f"{'better' if better else 'not better'}\n"
        f"  sweep: {sweep} (trials.jsonl, optimization_results.yaml, final_config.yaml)\n"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
