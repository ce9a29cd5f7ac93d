"""`make bench-vector-sweep`: the demo's whole sweep through SBX and through the vectorised path.

Side by side in one run on this machine, per seed (DEHB's and the trainings'): the demo
(`launchers/demo.py`) as `--env mountaincar-sbx` (one process a training) and as
`--env mountaincar` (rejax on gymnax, up to 9 trials a job in one program, PPO's batch size
fixed), each from a cold compilation cache. Both sides are timed by the same rule: the
sweep's wall-clock from its command to its last trial told (`DemoResult.sweep_seconds`),
then its incumbent and the baseline train and are judged by the own return as in the demo.

Pass criteria (printed): the vectorised sweep at least 20x faster in total wall-clock, and
on each path the incumbent better than its baseline beyond 2 standard errors on at least
4 of 5 seeds. Not a test: timings vary with the machine; the ratio measured side by side is
what to compare.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from hpo_rs.records import cpu_model  # noqa: E402
from launchers.demo import run_demo  # noqa: E402

SIDES = {"SBX": "mountaincar-sbx", "vectorised": "mountaincar"}
GOAL = 20.0


def main(argv: list[str] | None = None) -> int:
    """Both sides per seed; the table, the ratio and the criteria."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    args = parser.parse_args(argv)
    print(
        f"bench-vector-sweep, {time.strftime('%Y-%m-%d')}, {cpu_model()}, "
        f"Python {platform.python_version()}; seeds {args.seeds}",
        flush=True,
    )
    print("| seed | path | sweep s | incumbent (s.e.) | baseline (s.e.) | verdict |")
    print("|---|---|---|---|---|---|")
    totals = dict.fromkeys(SIDES, 0.0)
    better = dict.fromkeys(SIDES, 0)
    with tempfile.TemporaryDirectory() as folder:
        for seed in args.seeds:
            for side, demo in SIDES.items():
                cache = f"compilation_cache_dir={folder}/jax_{side}_{seed}"  # cold, per sweep
                result = run_demo(demo, seed, Path(folder) / side, True, (cache,))
                totals[side] += result.sweep_seconds
                better[side] += result.verdict.startswith("better")
                ours, base = result.incumbent, result.baseline
                print(
                    f"| {seed} | {side} | {result.sweep_seconds:.0f} | {ours.mean:.4g} "
                    f"({ours.error:.3g}) | {base.mean:.4g} ({base.error:.3g}) | "
                    f"{result.verdict.split(':')[0]} |",
                    flush=True,
                )
    ratio = totals["SBX"] / totals["vectorised"]
    need = 4 if len(args.seeds) == 5 else len(args.seeds) - len(args.seeds) // 5
    speed = ratio >= GOAL
    quality = all(n >= need for n in better.values())
    print(
        f"whole sweeps: SBX {totals['SBX']:.0f} s, vectorised {totals['vectorised']:.0f} s: "
        f"{ratio:.1f}x; goal >= {GOAL:g}x: {'PASS' if speed else 'FAIL'}"
    )
    print(
        f"better than the baseline beyond 2 s.e.: SBX {better['SBX']}/{len(args.seeds)}, "
        f"vectorised {better['vectorised']}/{len(args.seeds)}; goal >= {need} on both: "
        f"{'PASS' if quality else 'FAIL'}"
    )
    return 0 if speed and quality else 1


if __name__ == "__main__":
    raise SystemExit(main())
