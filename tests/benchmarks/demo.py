"""`make bench-demo`: the main demo (`launchers/demo.py`) on several seeds, one after another.

For each seed: the incumbent's and the baseline's objective with their standard errors over
the final evaluation episodes, and the verdict (better or worse only beyond two standard
errors of the difference). Pass criterion: better on at least 3 of 5 seeds and worse on none.
Exits 1 when it fails.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from hpo_rs.records import cpu_model  # noqa: E402
from launchers.demo import DEMOS, run_demo  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Run the demo per seed; print the table and the criterion."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--env", choices=sorted(DEMOS), default="mountaincar")
    parser.add_argument("--out", type=Path, default=ROOT / "outputs" / "bench-demo")
    args = parser.parse_args(argv)
    print(
        f"bench-demo {args.env}, {time.strftime('%Y-%m-%d')}, {cpu_model()}, "
        f"{platform.python_version()}; seeds {args.seeds}",
        flush=True,
    )
    print("| seed | incumbent (s.e.) | baseline (s.e.) | verdict | minutes |")
    print("|---|---|---|---|---|")
    words = []
    for seed in args.seeds:
        result = run_demo(args.env, seed, args.out, quiet=True)
        word = result.verdict.split()[0]
        words.append(word)
        print(
            f"| {seed} | {result.incumbent.mean:.4g} ({result.incumbent.error:.3g}) | "
            f"{result.baseline.mean:.4g} ({result.baseline.error:.3g}) | {result.verdict} | "
            f"{result.seconds / 60:.1f} |",
            flush=True,
        )
    better, worse = words.count("better"), words.count("worse")
    needed = -(-3 * len(args.seeds) // 5)  # 3 of 5
    passed = better >= needed and worse == 0
    print(
        f"criterion: better beyond 2 standard errors on at least {needed} of {len(args.seeds)} "
        f"seeds and worse on none: better {better}, worse {worse}, within the noise "
        f"{len(words) - better - worse} -> {'PASS' if passed else 'FAIL'}"
    )
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
