"""`make bench` (sweeper part): asynchronous vs batch-synchronous execution, and driver overhead.

(a) The tiny app of tests/plugin as real submitit-local jobs that sleep a budget-proportional,
    lognormal-noisy time, at 4 workers: the same DEHB sweep asynchronously (tell as results
    arrive) and in batches (each batch waits for its slowest job). Goal: >= 1.5x.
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

from helpers_backend import FunctionBackend, make_settings
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._impl import Outcome, SweepLoop
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace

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


def bench_async(brackets: int, workers: int, per_budget: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t_async = _sweep(Path(tmp) / "async", "async", brackets, workers, per_budget)
        t_batch = _sweep(Path(tmp) / "batch", "batch", brackets, workers, per_budget)
    print(
        f"(a) straggler workload, {brackets} brackets, {workers} workers: asynchronous {t_async:.1f} s, "
        f"batch-synchronous {t_batch:.1f} s, speed-up {t_batch / t_async:.2f}x (goal >= 1.5x)"
    )


def bench_overhead(brackets: int) -> None:
    space = to_configspace({f"p{i}": "interval(0.0, 1.0)" for i in range(8)}, seed=0)
    schedule = make_schedule(90, None, 3, 1)
    settings = make_settings(seeds=(1, 2, 3), n_workers=4)
    backend = FunctionBackend(
        lambda p, job: Outcome(True, values=(sum(v for k, v in p.items() if k[0] == "p"),))
    )
    with tempfile.TemporaryDirectory() as tmp:
        loop = SweepLoop(
            DEHB(space, schedule, 0, max_brackets=brackets),
            backend,
            settings,
            Path(tmp),
            schedule,
            lambda o: None,
        )
        start = time.perf_counter()
        loop.run()
        elapsed = time.perf_counter() - start
    n = len(loop.finished)
    print(
        f"(b) driver overhead: {n} trials x 3 seeds in {elapsed:.2f} s = {1000 * elapsed / n:.2f} ms per trial "
        "(ask, 3 submits, 3 results, tell, fsync'd journal, outputs rewritten; goal < 10 ms)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--brackets", type=int, default=5)
    parser.add_argument("--workers", type=int, default=4)
    parser.add_argument(
        "--per-budget", type=float, default=0.05, help="seconds of sleep per budget unit"
    )
    parser.add_argument("--overhead-brackets", type=int, default=30)
    args = parser.parse_args()
    bench_overhead(args.overhead_brackets)
    bench_async(args.brackets, args.workers, args.per_budget)


if __name__ == "__main__":
    main()
