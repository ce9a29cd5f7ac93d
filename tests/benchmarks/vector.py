"""`make bench-vector`: trainings per second, one process a training (SBX) vs trainings in one
vectorised program (rejax on gymnax), side by side in one run on this machine.

MountainCar-v0, PPO, 50,000 steps (`budget=demo`), SB3's documented PPO defaults on both
sides (1 env, n_steps 2048, batch 64, 10 epochs, 64x64 tanh networks), the energy term in the
reward of both (`hpo_rs/examples/mountain_car.py`: `energy` and `energy_jax`). Every case is
one fresh process, timed from its start to its last record written, by the same rule: start-up,
compilation (no persistent cache: `compilation_cache_dir=null`), training, every periodic and
final evaluation. SBX: `python -m hpo_rs` once per training. Vectorised: `python -m hpo_rs
seed=[...]`, whose job trains its k seeds in one vmapped program (the pack), each with its own
record. Peak memory is the process's maximum resident set.

Pass criterion (printed): a training in a pack of 24 is at least 20x faster than one SBX
training in its own process. Not a test: timings vary with the machine; the ratios measured
side by side are what to compare.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from hpo_rs.records import cpu_model  # noqa: E402

COMMON = ["algo=ppo", "budget=demo", "compilation_cache_dir=null", "save_policy=false"]
SBX = [
    "env=gymnasium",
    "env.id=MountainCar-v0",
    "env.reward.terms_fn=hpo_rs.examples.mountain_car:energy",
    "+env.reward.weights.energy=2.0",
]
VECTOR = [
    "env=gymnax",
    "env.id=MountainCar-v0",
    "env.reward.terms_fn=hpo_rs.examples.mountain_car:energy_jax",
    "+env.reward.weights.energy=2.0",
]
PACKS = (1, 3, 8, 24)
GOAL = 20.0


def _job(overrides: list[str], folder: Path) -> tuple[float, float, list[dict]]:
    """One `python -m hpo_rs` process: wall seconds, peak MB, its records."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    command = [sys.executable, "-m", "hpo_rs", *COMMON, *overrides, f"hydra.run.dir={folder}"]
    folder.mkdir(parents=True)
    log = folder / "bench.log"
    start = time.perf_counter()
    with log.open("w") as out:
        child = subprocess.Popen(command, cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(child.pid, 0)  # this child's own peak, not all children's
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise SystemExit(f"bench-vector: {' '.join(command)} failed:\n{log.read_text()[-3000:]}")
    peak = usage.ru_maxrss / 1024
    records = [json.loads(p.read_text()) for p in sorted(folder.rglob("run_record.json"))]
    return wall, peak, records


def main(argv: list[str] | None = None) -> int:
    """Measure every case; print the table and the criterion."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sbx-repeats", type=int, default=2)
    parser.add_argument("--packs", type=int, nargs="+", default=list(PACKS))
    args = parser.parse_args(argv)
    print(
        f"bench-vector, {time.strftime('%Y-%m-%d')}, {cpu_model()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}: MountainCar-v0 PPO, 50,000 steps, SB3's defaults",
        flush=True,
    )
    print("| case | trainings | wall s | s a training | trainings/s | peak MB | speed-up |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="bench_vector_") as tmp:
        walls = []
        for r in range(args.sbx_repeats):
            wall, peak, records = _job([*SBX, f"seed={r}"], Path(tmp) / f"sbx_{r}")
            walls.append(wall)
            assert len(records) == 1 and records[0]["env_steps"] >= 49_000
        sbx = sum(walls) / len(walls)
        print(
            f"| SBX, one process a training | 1 | {sbx:.1f} | {sbx:.1f} | {1 / sbx:.3f} | "
            f"{peak:.0f} | 1.0x |",
            flush=True,
        )
        speedups = {}
        for k in args.packs:
            seeds = "[" + ",".join(str(s) for s in range(k)) + "]"
            wall, peak, records = _job([*VECTOR, f"seed={seeds}"], Path(tmp) / f"pack_{k}")
            assert len(records) == k and all(r["env_steps"] >= 49_000 for r in records)
            compile_s = records[0]["compile_wall_s"]
            speedups[k] = sbx / (wall / k)
            print(
                f"| rejax, {k} in one program (compile {compile_s:.1f} s) | {k} | {wall:.1f} | "
                f"{wall / k:.2f} | {k / wall:.3f} | {peak:.0f} | {speedups[k]:.1f}x |",
                flush=True,
            )
    largest = max(speedups)
    passed = speedups[largest] >= GOAL
    print(
        f"criterion: a training in a pack of {largest} at least {GOAL:.0f}x faster than one SBX "
        f"training in its own process: {speedups[largest]:.1f}x -> {'PASS' if passed else 'FAIL'}"
    )
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
