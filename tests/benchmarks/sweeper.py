"""`make bench` (sweeper part): asynchronous vs batch-synchronous execution, and driver overhead.

(a) What it measures: scheduling, not process start-up. The tiny app of tests/plugin runs as
    real submitit-local jobs that sleep budget x `--per-budget` seconds x lognormal(0, 0.6)
    noise (stragglers, as in a real rung; 2-18 s per job by default, against about 1-2 s of
    Python and Hydra start-up, reported separately from jobs that sleep 0 s). The same DEHB
    sweep runs asynchronously (tell as results arrive) and in batches (each batch waits for
    its slowest job) at 4 and 8 workers, `--repeats` times each; min / median / max of the
    wall times and of the speed-up. Goal: median >= 1.5x at 8 workers.
(b) Driver overhead per trial: the sweep loop with jobs that cost nothing (an in-process
    backend), journal and outputs included. Goal: < 10 ms.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "plugin"))

from helpers_backend import FunctionBackend, make_conf
from hydra_plugins.hpo_rs_sweeper.api import DEHB, Outcome, SweepLoop, make_schedule, to_configspace

APP = Path(__file__).resolve().parents[1] / "plugin" / "app" / "app.py"


def _sweep(sweep_dir: Path, mode: str, brackets: int, workers: int, per_budget: float) -> float:
    env = {**os.environ, "SWEEP_DIR": str(sweep_dir)}
    start = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            str(APP),
            "-m",
            "hydra/launcher=submitit_local",
            f"hydra.launcher.submitit_folder={sweep_dir}/.submitit/%j",
            f"hydra.sweeper.mode={mode}",
            f"hydra.sweeper.n_workers={workers}",
            f"hydra.sweeper.limits.brackets={brackets}",
            "hydra.sweeper.seeds.values=[1]",
            f"sleep_per_budget={per_budget}",
            "sleep_noise=0.6",
        ],
        env=env,
        check=True,
        capture_output=True,
    )
    return time.perf_counter() - start


def bench_async(brackets: int, workers: list[int], per_budget: float, repeats: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        startup = _sweep(Path(tmp) / "startup", "async", 1, 1, 0.0) / 13  # 13 trials, 1 seed
        print(f"(a) start-up overhead: {startup:.2f} s per job (jobs that sleep 0 s, 1 worker)")
        for n in workers:
            ratios, walls = [], {"async": [], "batch": []}
            for r in range(repeats):
                for mode in ("async", "batch"):
                    walls[mode].append(
                        _sweep(Path(tmp) / f"{mode}_{n}_{r}", mode, brackets, n, per_budget)
                    )
                ratios.append(walls["batch"][-1] / walls["async"][-1])
            stats = {k: sorted(v) for k, v in walls.items()}
            ratios.sort()
            print(
                f"    {brackets} brackets, {n} workers, {repeats} runs: asynchronous "
                f"{_spread(stats['async'])} s, batch {_spread(stats['batch'])} s, speed-up "
                f"min {ratios[0]:.2f} / median {ratios[len(ratios) // 2]:.2f} / max "
                f"{ratios[-1]:.2f}x" + (" (goal: median >= 1.5x)" if n == max(workers) else "")
            )


def _spread(values: list[float]) -> str:
    return f"{values[0]:.1f} / {values[len(values) // 2]:.1f} / {values[-1]:.1f}"


def bench_overhead(brackets: int) -> None:
    space = to_configspace({f"p{i}": "interval(0.0, 1.0)" for i in range(8)}, seed=0)
    schedule = make_schedule(90, None, 3, 1)
    settings = make_conf(seeds=(1, 2, 3), n_workers=4)
    backend = FunctionBackend(
        lambda p, job: Outcome(True, values=(sum(v for k, v in p.items() if k[0] == "p"),))
    )
    with tempfile.TemporaryDirectory() as tmp:
        loop = SweepLoop(
            DEHB(space, schedule, 0, max_brackets=brackets),
            backend,
            settings,
            Path(tmp),
            lambda o: None,
        )
        start = time.perf_counter()
        loop.run()
        elapsed = time.perf_counter() - start
    n = len(loop.state.trials)
    print(
        f"(b) driver overhead: {n} trials x 3 seeds in {elapsed:.2f} s = {1000 * elapsed / n:.2f} ms per trial "
        "(ask, 3 submits, 3 results, tell, fsync'd journal, outputs rewritten; goal < 10 ms)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--brackets", type=int, default=4)
    parser.add_argument("--workers", type=int, nargs="+", default=[4, 8])
    parser.add_argument(
        "--per-budget", type=float, default=0.2, help="seconds of sleep per budget unit"
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--overhead-brackets", type=int, default=30)
    args = parser.parse_args()
    bench_overhead(args.overhead_brackets)
    bench_async(args.brackets, args.workers, args.per_budget, args.repeats)


if __name__ == "__main__":
    main()
