"""`make demo`: the paper's method in minutes, and whether it beat the baseline.

The main demo shapes MountainCar-v0 (PPO): its own reward (-1 per step until the flag) is
hard to learn from in 50,000 steps, and a potential-based energy term
(`hpo_rs/examples/mountain_car.py`, a terms function as a user writes one) can be weighted
in. DEHB searches PPO's hyperparameters and both weights together (`search=combined`,
`budget=demo`: three brackets, 50k steps at the full rung) through `python -m hpo_rs -m`;
then the baseline (the environment's own reward, SB3's PPO defaults) trains at the same full
budget on the same seed; both are judged by the environment's own, unshaped return. It runs
on the vectorised path (rejax's PPO on gymnax, `env=gymnax`, trials packed into jobs of one
program); `--env mountaincar-sbx` runs the same sweep through SBX, one process a training.
Then one line, `incumbent <value> vs baseline <value> (<direction>)`, the per-seed values,
their standard errors over the final evaluation episodes, a verdict that calls a difference
within two standard errors what it is, the sweep's figure (`python -m analysis sweep`) and
the incumbent's saved policy with the command that renders it. `--env lunarlander` runs an
earlier demo (LunarLander PPO, smoke budget). It composes command lines and reads the files
the sweeper and the task write; it imports neither.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from launchers.campaign_plan import RECORD

ROOT = Path(__file__).resolve().parent.parent
DEMOS = {
    "mountaincar": [
        "env=gymnax",
        "env.id=MountainCar-v0",
        "env.reward.terms_fn=hpo_rs.examples.mountain_car:energy_jax",
        "algo=ppo",
        "budget=demo",
        "~search_space.hpo.batch_size",
        "hydra.sweeper.pack.size=9",
        "hydra.sweeper.warm_workers=true",
    ],
    "mountaincar-sbx": [
        "env=gymnasium",
        "env.id=MountainCar-v0",
        "env.reward.terms_fn=hpo_rs.examples.mountain_car:energy",
        "algo=ppo",
        "budget=demo",
    ],
    "lunarlander": ["env=lunarlander", "algo=ppo", "budget=smoke"],
}
"""The sweep's task of each demo; the baseline is the same task with no weight overridden."""

NOTES = {
    "mountaincar": "vectorised path: rejax's PPO on gymnax's MountainCar-v0, up to 9 trials a "
    "job trained in one program, jobs in warm workers that keep their compiled programs; "
    "PPO's batch size is fixed at SB3's 64 (not searched), so every budget is one program "
    "(`make demo-sbx`: the same sweep through SBX, one process a training)",
    "mountaincar-sbx": "SBX path: one process a training (`make demo`: the vectorised path)",
}
"""What the demo says it does differently from the paper's setting, before it starts."""


def _run(args: list[str], quiet: bool = False) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "hpo_rs", *args],
        cwd=ROOT,
        stdout=subprocess.DEVNULL if quiet else None,
        stderr=subprocess.DEVNULL if quiet else None,
    )
    if done.returncode != 0:
        raise SystemExit(f"demo: `python -m hpo_rs {' '.join(args)}` failed ({done.returncode})")


@dataclass(frozen=True)
class Estimate:
    """A mean objective over seeds and its standard error over the final evaluation episodes."""

    mean: float
    error: float
    per_seed: tuple[float, ...]


def estimate(records: list[dict[str, Any]]) -> Estimate:
    """The seeds' mean objective and its standard error (each seed's std / sqrt(episodes)).

    The objective is the single-objective mean o_goal, so its error is the episodes' spread.
    """
    values = tuple(float(r["objective_value"]) for r in records)
    variance = sum(float(r["o_goal_std"]) ** 2 / int(r["n_episodes"]) for r in records)
    return Estimate(sum(values) / len(values), math.sqrt(variance) / len(values), values)


def verdict(incumbent: Estimate, baseline: Estimate, direction: str) -> str:
    """Better or worse only beyond two standard errors of the difference."""
    gain = (
        baseline.mean - incumbent.mean
        if direction == "minimize"
        else incumbent.mean - baseline.mean
    )
    noise = 2 * math.hypot(incumbent.error, baseline.error)
    if gain > noise:
        return f"better by {gain:.4g} (more than 2 standard errors, {noise:.3g})"
    if gain < -noise:
        return f"worse by {-gain:.4g} (more than 2 standard errors, {noise:.3g})"
    return (
        f"not distinguishable from the baseline: the difference {gain:+.4g} is within 2 "
        f"standard errors ({noise:.3g}) of the final evaluation episodes"
    )


def _incumbent(sweep: Path) -> tuple[list[dict[str, Any]], str]:
    """The run records of the sweep's full-budget incumbent (one per seed), and the direction."""
    path = sweep / "optimization_results.yaml"
    if not path.is_file():  # no trial reached the incumbent rule's budget (or none succeeded)
        raise SystemExit(
            f"demo: the sweep in {sweep} ended without an incumbent (no {path.name}): no "
            "trial finished at the budget its incumbent rule needs; its trials are in "
            "trials.jsonl (a larger `hydra.sweeper.limits.n_trials` or more brackets give one)"
        )
    results: Any = OmegaConf.to_container(OmegaConf.load(path))
    records = [
        {**json.loads((sweep / d / RECORD).read_text()), "_dir": str(sweep / d)}
        for d in results["job_dirs"]  # the incumbent's job folders
    ]
    return records, results["direction"]


@dataclass(frozen=True)
class DemoResult:
    """What one demo run found: both estimates, the verdict and where its files are."""

    incumbent: Estimate
    baseline: Estimate
    direction: str
    verdict: str
    seeds: tuple[int, ...]  # the sweep's training seeds, which the baseline trains on too
    sweep: Path
    incumbent_dirs: tuple[Path, ...]
    baseline_dirs: tuple[Path, ...]
    seconds: float  # the whole demo: sweep and baseline
    sweep_seconds: float


def run_demo(
    demo: str, seed: int, out: Path, quiet: bool = False, overrides: tuple[str, ...] = ()
) -> DemoResult:
    """Sweep (DEHB seeded with `seed`, trainings on seed `seed`), baseline, verdict.

    `overrides` reach the sweep and the baseline alike (a smaller budget, say), after the
    demo's task, so both are still judged under one setting.
    """
    start = time.perf_counter()
    task = [*DEMOS[demo], *overrides]
    sweep = out / f"{time.strftime('%Y-%m-%d_%H-%M-%S')}_seed{seed}"
    seeding = [f"sweep_budget.seeds=[{seed}]", f"hydra.sweeper.seed={seed}"]
    _run([*task, *seeding, f"hydra.sweep.dir={sweep}", "-m"], quiet)
    sweep_seconds = time.perf_counter() - start
    records, direction = _incumbent(sweep)  # before the baseline: no incumbent, no baseline
    # the sweep's resolved seeds (multirun.yaml holds `${hpo_rs.sweep_seeds:}`, unresolved)
    seeds = OmegaConf.load(sweep / "fidelity_schedule.yaml").seeds
    baseline, baseline_dirs = [], []
    for training_seed in seeds:  # the baseline at the full budget, on the sweep's own seeds
        run_dir = sweep / "baseline" / f"seed_{training_seed}"
        _run([*task, f"seed={training_seed}", f"hydra.run.dir={run_dir}"], quiet)
        baseline.append(json.loads((run_dir / RECORD).read_text()))
        baseline_dirs.append(run_dir)
    ours, base = estimate(records), estimate(baseline)
    return DemoResult(
        incumbent=ours,
        baseline=base,
        direction=direction,
        verdict=verdict(ours, base, direction),
        seeds=tuple(int(s) for s in seeds),
        sweep=sweep,
        incumbent_dirs=tuple(Path(r["_dir"]) for r in records),
        baseline_dirs=tuple(baseline_dirs),
        seconds=time.perf_counter() - start,
        sweep_seconds=sweep_seconds,
    )


def main(argv: list[str] | None = None) -> int:
    """Sweep, baseline, verdict, figure, policy."""
    parser = argparse.ArgumentParser(prog="python -m launchers.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    parser.add_argument("--env", choices=sorted(DEMOS), default="mountaincar")
    parser.add_argument(
        "--seed", type=int, default=5, help="the trainings' seed and DEHB's (default 5)"
    )
    parser.add_argument(
        "overrides",
        nargs="*",
        metavar="KEY=VALUE",
        help="Hydra overrides for the sweep and the baseline alike, after the demo's task "
        "(e.g. budget.step_scale.default=0.01 for a shorter demo)",
    )
    args = parser.parse_args(argv)
    out = (ROOT / args.out).resolve() if not args.out.is_absolute() else args.out
    if args.env in NOTES:
        sys.stdout.write(f"demo {args.env}: {NOTES[args.env]}\n")
        sys.stdout.flush()
    result = run_demo(args.env, args.seed, out, overrides=tuple(args.overrides))
    sweep, ours, base, direction = result.sweep, result.incumbent, result.baseline, result.direction
    seeds = list(result.seeds)
    drawn = subprocess.run(
        [sys.executable, "-m", "analysis", "sweep", str(sweep)], cwd=ROOT, capture_output=True
    )
    figure = (
        str(sweep / "figures" / "sweep.png")
        if drawn.returncode == 0
        else f"not drawn (`python -m analysis sweep` failed: {drawn.stderr.decode()[-300:]})"
    )
    sys.stdout.write(
        f"incumbent {ours.mean:.4g} vs baseline {base.mean:.4g} ({direction})\n"
        f"  per seed {seeds}: incumbent {[round(v, 4) for v in ours.per_seed]}, baseline "
        f"{[round(v, 4) for v in base.per_seed]}; standard errors {ours.error:.3g} and "
        f"{base.error:.3g}\n"
        f"  the incumbent is {result.verdict}\n"
        f"  sweep: {sweep} (trials.jsonl, optimization_results.yaml, final_config.yaml)\n"
        f"  figure: {figure}\n"
        f"  {_policy_line('incumbent', result.incumbent_dirs[0])}\n"
        f"  {_policy_line('baseline', result.baseline_dirs[0])}\n"
        f"  ({result.seconds / 60:.1f} min)\n"
    )
    return 0


def _policy_line(name: str, job_dir: Path) -> str:
    policy = job_dir / "policy.zip"
    if not policy.is_file():
        return f"{name}'s policy: none saved in {job_dir}"
    gif = job_dir / "episode.gif"
    try:
        shown = job_dir.relative_to(ROOT)
        gif = gif.relative_to(ROOT)
    except ValueError:
        shown = job_dir
    python = Path(sys.executable)
    try:
        python = python.relative_to(ROOT)
    except ValueError:
        pass
    return f"{name}'s policy: {policy}; watch it: {python} -m hpo_rs play {shown} --out {gif}"


if __name__ == "__main__":
    raise SystemExit(main())
