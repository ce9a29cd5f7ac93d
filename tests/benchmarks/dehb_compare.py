"""`make bench-dehb`: our DEHB against the reference `dehb` 0.1.2 and random search.

Every method is scored by one rule: the configuration with the best observed value among its
full-budget evaluations, regret = its noise-free full-budget value minus the optimum. The
problems (`mf_problems.py`) cover smooth low-dimensional, 6- and 8-dimensional, noisy, mixed
and misleading-fidelity cases. The paper's settings: eta 3, rungs max/9, max/3, max (9, 27,
81), mutation 0.2, crossover 0.5, rand1_bin; 30 and 50 brackets (its SAC and PPO runs); both
DEHBs sequential ask/tell; random search gets the same total budget in full-budget trials.

`dehb` runs in an isolated virtual environment this script creates under `.cache/dehb-venv`
(it pins numpy < 2 and drags dask, distributed and pyarrow) and imports the same problem file.

Pass criteria, per problem and bracket count (the exit status is 1 if any fails):
  P(ours beats dehb) >= 0.5 or Mann-Whitney p > 0.05; ours' tail no heavier than dehb's (of
  the runs above the pooled 90th percentile, ours are not significantly more: one-sided
  Fisher exact p > 0.05); ours' duplicate rate <= dehb's. "Ours' worst <= dehb's worst" is
  printed beside them, with the same comparison of the reference against itself on other
  seeds (`--seeds` more, from seed `--seeds`): one maximum of 100 runs is mostly luck, and
  the reference fails that criterion against itself on about half the rows (10 of 16 on
  2026-12-17), so it cannot decide a pass. The asynchronous run (8 workers, lognormal job
  durations, through the sweep loop with a simulated clock) must not be significantly worse
  than the reference driven the same way (its ask/tell with 8 jobs outstanding, the same
  simulated durations): P(ours async beats dehb async) >= 0.5 or p > 0.05. Whether its median
  stays within 10 % of the sequential one (or 0.01 absolute) is printed beside it: results
  still running when a trial is drawn cost every asynchronous DEHB, the reference more (its
  medians grow 30-124 %), and only idle workers remove that cost (README, Performance).
"""

from __future__ import annotations

import argparse
import hashlib
import heapq
import json
import math
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from hydra_plugins.hpo_rs_sweeper.api import (
    DEHB,
    Outcome,
    RandomSearch,
    Schedule,
    SweepLoop,
    config_key,
    make_schedule,
    to_configspace,
)
from scipy.stats import fisher_exact, mannwhitneyu

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "plugin"))
from helpers_backend import make_conf  # noqa: E402
from mf_problems import PROBLEMS, Problem  # noqa: E402

ROOT = HERE.parents[1]
VENV = ROOT / ".cache" / "dehb-venv"
DEHB_CACHE = ROOT / ".cache" / "dehb-runs"  # the reference's runs, keyed by all they depend on
MAX_BUDGET = 81
COLLAPSE = 0.01  # population diversity (mean per-dimension std in [0, 1]) below this: collapsed

Run = dict[str, Any]  # history: [(cumulative cost, budget, observed, true)], dup_rate, diversity


def _grammar(param: tuple[str, str, tuple[Any, ...]]) -> str:
    _, kind, args = param
    if kind == "float":
        return f"interval({float(args[0])}, {float(args[1])})"
    if kind == "logfloat":
        return f"tag(log, interval({float(args[0])}, {float(args[1])}))"
    if kind == "int":
        return f"int(interval({int(args[0])}, {int(args[1])}))"
    return "choice(" + ", ".join(str(a) for a in args) + ")"


def _space(problem: Problem, seed: int) -> Any:
    return to_configspace({p[0]: _grammar(p) for p in problem.params}, seed=seed)


def _schedule() -> Schedule:
    return make_schedule(MAX_BUDGET, None, 3, 1)


def _diversity(vectors: list[tuple[float, ...]]) -> float:
    return float(np.mean(np.std(np.asarray(vectors), axis=0))) if len(vectors) > 1 else 0.0


def _record(problem: Problem, trials: list[tuple[dict[str, Any], int, float]]) -> Run:
    """A run's history from its (config, budget, observed) in evaluation order."""
    cost, seen, dups, history = 0.0, set(), 0, []
    for config, budget, observed in trials:
        key = (budget, config_key(config))
        dups += key in seen
        seen.add(key)
        cost += budget
        history.append((cost, budget, observed, problem.true(config)))
    return {"history": history, "dup_rate": dups / max(1, len(trials))}


def run_ours(name: str, seed: int, brackets: int) -> Run:
    problem = PROBLEMS[name]
    opt = DEHB(_space(problem, seed), _schedule(), seed, max_brackets=brackets)
    noise = np.random.default_rng([seed, 1234])
    trials = []
    while not opt.is_finished():
        trial = opt.ask()
        assert trial is not None
        observed = problem.observe(trial.config, trial.budget / MAX_BUDGET, noise)
        opt.tell(trial.trial_id, observed)
        trials.append((trial.config, trial.budget, observed))
    run = _record(problem, trials)
    run["diversity"] = _diversity([v for v, _ in opt.population[-1]])
    return run


def run_random(name: str, seed: int, n_trials: int) -> Run:
    problem = PROBLEMS[name]
    opt = RandomSearch(_space(problem, seed), _schedule(), seed, max_trials=n_trials)
    noise = np.random.default_rng([seed, 1234])
    trials = []
    while (trial := opt.ask()) is not None:
        observed = problem.observe(trial.config, 1.0, noise)
        opt.tell(trial.trial_id, observed)
        trials.append((trial.config, trial.budget, observed))
    return _record(problem, trials)


class SimulatedClusterBackend:
    """The sweep loop's asynchronous backend protocol on a simulated clock.

    A job's duration is its budget times seeded lognormal noise (sigma 0.5, stragglers as in a
    real rung); `poll` returns the job that finishes first and advances the clock.
    """

    jobs_outlive_driver = False

    def __init__(self, problem: Problem, seed: int) -> None:
        self.problem = problem
        self.names = {p[0]: p for p in problem.params}
        self.rng = np.random.default_rng([seed, 99])
        self.noise = np.random.default_rng([seed, 1234])
        self.now = 0.0
        self.queue: list[tuple[float, int, list[str]]] = []

    def _config(self, overrides: list[str]) -> tuple[dict[str, Any], int]:
        config: dict[str, Any] = {}
        budget = 0
        for item in overrides:
            key, value = item.split("=", 1)
            if key == "budget":
                budget = int(value)
            elif key in self.names:
                kind = self.names[key][1]
                config[key] = (
                    int(value) if kind == "int" else value if kind == "cat" else float(value)
                )
        return config, budget

    def submit(self, overrides: list[str], job_num: int) -> str:
        _, budget = self._config(overrides)
        duration = budget * float(self.rng.lognormal(0.0, 0.5))
        heapq.heappush(self.queue, (self.now + duration, job_num, overrides))
        return f"j{job_num}"

    def poll(self) -> list[tuple[str, Outcome]]:
        if not self.queue:
            return []
        self.now, job_num, overrides = heapq.heappop(self.queue)
        config, budget = self._config(overrides)
        value = self.problem.observe(config, budget / MAX_BUDGET, self.noise)
        return [(f"j{job_num}", Outcome(True, (value,)))]

    def cancel(self, job_id: str) -> None:
        raise AssertionError("the benchmark sets no limit that cancels")

    def attach(self, job_id: str) -> bool:
        return False


ASYNC_WORKERS = 8


def run_async(name: str, seed: int, brackets: int, workers: int = ASYNC_WORKERS) -> Run:
    problem = PROBLEMS[name]
    opt = DEHB(_space(problem, seed), _schedule(), seed, max_brackets=brackets)
    backend = SimulatedClusterBackend(problem, seed)
    with tempfile.TemporaryDirectory() as tmp:
        loop = SweepLoop(
            opt,
            backend,  # type: ignore[arg-type]
            make_conf(seeds=(0,), n_workers=workers, max_failure_rate=1.0),
            Path(tmp),
            lambda overrides: None,
        )
        loop.run()
    ordered = sorted(opt.trials.values(), key=lambda t: t.trial_id)
    trials = [(t.config, t.budget, opt.fitness[t.trial_id]) for t in ordered]
    return _record(problem, trials)


DEHB_SIDE = """
import heapq, importlib.util, json, sys, tempfile
import numpy as np
import ConfigSpace as CS
from dehb import DEHB
spec = importlib.util.spec_from_file_location("mf_problems", sys.argv[1])
mf = importlib.util.module_from_spec(spec); sys.modules["mf_problems"] = mf; spec.loader.exec_module(mf)
name, seeds, n_evals = sys.argv[2], json.loads(sys.argv[3]), int(sys.argv[4])
workers = int(sys.argv[5])  # jobs outstanding, durations as SimulatedClusterBackend's
problem = mf.PROBLEMS[name]
def hp(p):
    n, kind, args = p
    if kind == "float": return CS.Float(n, (float(args[0]), float(args[1])))
    if kind == "logfloat": return CS.Float(n, (float(args[0]), float(args[1])), log=True)
    if kind == "int": return CS.Integer(n, (int(args[0]), int(args[1])))
    return CS.Categorical(n, list(args))
def plain(v):
    return v.item() if isinstance(v, np.generic) else v
out = []
for seed in seeds:
    cs = CS.ConfigurationSpace(seed=seed)
    cs.add([hp(p) for p in problem.params])
    noise = np.random.default_rng([seed, 1234])
    with tempfile.TemporaryDirectory() as tmp:
        opt = DEHB(cs=cs, f=None, min_fidelity=9, max_fidelity=81, eta=3, n_workers=1,
                   mutation_factor=0.2, crossover_prob=0.5, strategy="rand1_bin", seed=seed,
                   output_path=tmp, log_level="ERROR", save_freq=None)
        # `workers` jobs outstanding on a simulated clock; 1 is sequential ask/tell
        trials, running, now = [], [], 0.0
        durations = np.random.default_rng([seed, 99])
        for asked in range(n_evals):
            job = opt.ask()
            config = {k: plain(v) for k, v in dict(job["config"]).items()}
            budget = int(round(job["fidelity"]))
            finish = now + budget * float(durations.lognormal(0.0, 0.5))
            heapq.heappush(running, (finish, asked, job, config, budget))
            while running and (len(running) >= workers or asked == n_evals - 1):
                now, _, job, config, budget = heapq.heappop(running)
                observed = float(problem.observe(config, budget / 81, noise))
                opt.tell(job, {"fitness": observed, "cost": budget})
                trials.append((config, budget, observed))
        top = max(opt.de)
        pop = np.asarray(opt.de[top].population, dtype=float)
        diversity = float(np.mean(np.std(pop, axis=0))) if len(pop) > 1 else 0.0
    out.append({"trials": trials, "diversity": diversity})
print(json.dumps(out))
"""


def ensure_dehb_venv() -> Path:
    python = VENV / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", "dehb==0.1.2"], check=True)
    return python


def run_dehb(
    python: Path, name: str, seeds: list[int], n_evals: int, workers: int = 1
) -> list[Run]:
    """The reference's runs; kept in `DEHB_CACHE` under a key of everything they depend on.

    The reference does not change between runs of the bench (pinned, seeded, its side script
    and the problems are in the key), so rerunning it only repeats the same numbers.
    """
    key = hashlib.sha256(
        json.dumps(
            [DEHB_SIDE, (HERE / "mf_problems.py").read_text(), name, seeds, n_evals, workers]
        ).encode()
    ).hexdigest()[:16]
    cached = DEHB_CACHE / f"{name}-{n_evals}-{workers}-{key}.json"
    if cached.exists():
        stdout = cached.read_text()
    else:
        stdout = _run_dehb_side(python, name, seeds, n_evals, workers)
        DEHB_CACHE.mkdir(parents=True, exist_ok=True)
        partial = cached.with_suffix(".part")
        partial.write_text(stdout)
        partial.replace(cached)
    runs = []
    for raw in json.loads(stdout):
        run = _record(PROBLEMS[name], [(c, b, o) for c, b, o in raw["trials"]])
        run["diversity"] = raw["diversity"]
        runs.append(run)
    return runs


def _run_dehb_side(python: Path, name: str, seeds: list[int], n_evals: int, workers: int) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "dehb_side.py"
        script.write_text(DEHB_SIDE)
        result = subprocess.run(
            [
                str(python),
                str(script),
                str(HERE / "mf_problems.py"),
                name,
                json.dumps(seeds),
                str(n_evals),
                str(workers),
            ],
            check=True,
            capture_output=True,
            text=True,
        )
    return str(result.stdout.strip().splitlines()[-1])


def _regret_at(run: Run, optimum: float, cost_limit: float) -> float:
    """The scoring rule at a point of the budget: best observed full-budget trial so far."""
    full = [
        (obs, true)
        for cost, b, obs, true in run["history"]
        if b == MAX_BUDGET and cost <= cost_limit + 1e-9
    ]
    if not full:
        return math.inf
    return min(full, key=lambda ot: ot[0])[1] - optimum


def _n_evals(brackets: int) -> int:
    schedule = _schedule()
    return sum(sum(schedule.bracket_sizes(schedule.bracket_s(i))) for i in range(brackets))


def _total_cost(brackets: int) -> float:
    return _schedule().total_full_budget_equivalents(brackets) * MAX_BUDGET


def _task(args: tuple[str, str, int, int]) -> tuple[str, str, int, list[Run]]:
    method, name, brackets, n_seeds = args
    if method == "ours":
        return method, name, brackets, [run_ours(name, s, brackets) for s in range(n_seeds)]
    if method == "async":
        return method, name, brackets, [run_async(name, s, brackets) for s in range(n_seeds)]
    n_rs = int(_total_cost(brackets) // MAX_BUDGET)
    return method, name, brackets, [run_random(name, s, n_rs) for s in range(n_seeds)]


def _dehb_task(args: tuple[str, str, int, int, int]) -> tuple[str, str, int, list[Run]]:
    """The reference's runs: `dehb` (seeds 0..n-1), `dehb_async`, `dehb_other` (seeds n..2n-1)."""
    method, name, brackets, n_seeds, workers = args
    first = n_seeds if method == "dehb_other" else 0
    seeds = list(range(first, first + n_seeds))
    return (
        method,
        name,
        brackets,
        run_dehb(VENV / "bin" / "python", name, seeds, _n_evals(brackets), workers),
    )


def tail_test(ours: np.ndarray, theirs: np.ndarray) -> tuple[int, int, float]:
    """Runs of each above the pooled 90th percentile, and the one-sided Fisher exact p that
    ours are more (the tail criterion: a heavier tail is one significantly more populated)."""
    cut = np.quantile(np.concatenate([ours, theirs]), 0.9)
    above_ours, above_theirs = int((ours > cut).sum()), int((theirs > cut).sum())
    table = [[above_ours, len(ours) - above_ours], [above_theirs, len(theirs) - above_theirs]]
    return above_ours, above_theirs, float(fisher_exact(table, alternative="greater")[1])


Results = dict[tuple[str, str, int], list[Run]]


def _finals(results: Results, method: str, name: str, brackets: int) -> np.ndarray:
    """Final regrets of one method's runs on one problem (the scoring rule at the end)."""
    optimum = PROBLEMS[name].optimum
    return np.array([_regret_at(r, optimum, math.inf) for r in results[(method, name, brackets)]])


def _p_beats(ours: np.ndarray, theirs: np.ndarray) -> tuple[float, float]:
    """P(an ours run beats a their run) and the two-sided Mann-Whitney p."""
    u, p = mannwhitneyu(ours, theirs, alternative="two-sided")
    return 1 - u / (len(ours) * len(theirs)), float(p)  # U counts ours > theirs (worse) pairs


def _collect(args: argparse.Namespace) -> Results:
    async_seeds = args.async_seeds or args.seeds
    tasks: list[Any] = []
    for name in args.problems:
        for brackets in args.brackets:
            tasks += [("ours", name, brackets, args.seeds), ("random", name, brackets, args.seeds)]
        tasks.append(("async", name, min(args.brackets), async_seeds))
    references = ("dehb",) if args.no_calibration else ("dehb", "dehb_other")
    results: Results = {}
    with ProcessPoolExecutor(args.jobs) as pool:
        dehb_futures = [
            pool.submit(_dehb_task, (method, n, b, args.seeds, 1))
            for method in references
            for n in args.problems
            for b in args.brackets
        ] + [
            pool.submit(
                _dehb_task, ("dehb_async", n, min(args.brackets), async_seeds, ASYNC_WORKERS)
            )
            for n in args.problems
        ]
        for method, name, brackets, runs in pool.map(_task, tasks):
            results[(method, name, brackets)] = runs
        for future in dehb_futures:
            method, name, brackets, runs = future.result()
            results[(method, name, brackets)] = runs
    return results


def _print_method(results: Results, method: str, name: str, brackets: int) -> None:
    runs = results[(method, name, brackets)]
    problem, total = PROBLEMS[name], _total_cost(brackets)
    final = _finals(results, method, name, brackets)
    anytime = [
        np.median([_regret_at(r, problem.optimum, f * total) for r in runs])
        for f in (0.25, 0.5, 1.0)
    ]
    collapse = (
        f", collapsed {100 * np.mean([r['diversity'] < COLLAPSE for r in runs]):.0f} %"
        if "diversity" in runs[0]
        else ""
    )
    dup = 100 * np.mean([r["dup_rate"] for r in runs])
    print(
        f"  {method:7s} {np.median(final):8.4f} / {final.mean():8.4f} / {np.quantile(final, 0.9):8.4f} / "
        f"{final.max():8.4f}   anytime {anytime[0]:.4f} {anytime[1]:.4f} {anytime[2]:.4f}   "
        f"duplicates {dup:.2f} %{collapse}"
    )


def _report_sequential(results: Results, args: argparse.Namespace) -> list[str]:
    """The per-problem table and criteria; returns the failed rows."""
    failures, literal_misses, reference_misses = [], [], []
    for brackets in args.brackets:
        total = _total_cost(brackets)
        print(f"\n== {brackets} brackets ({total / MAX_BUDGET:.0f} full-budget equivalents) ==")
        for name in args.problems:
            print(f"{name} ({PROBLEMS[name].kind})")
            for method in ("ours", "dehb", "random"):
                _print_method(results, method, name, brackets)
            ours, theirs = (_finals(results, m, name, brackets) for m in ("ours", "dehb"))
            p_beats, p = _p_beats(ours, theirs)
            dup_ours, dup_theirs = (
                np.mean([r["dup_rate"] for r in results[(m, name, brackets)]])
                for m in ("ours", "dehb")
            )
            above_ours, above_theirs, p_tail = tail_test(ours, theirs)
            checks = {
                "P(ours beats dehb) >= 0.5 or p > 0.05": p_beats >= 0.5 or p > 0.05,
                "tail no heavier than dehb's (Fisher p > 0.05)": p_tail > 0.05,
                "duplicates <= dehb's": dup_ours <= dup_theirs + 1e-12,
            }
            failed = [k for k, v in checks.items() if not v]
            verdict = "FAIL " + "; ".join(failed) if failed else "PASS"
            tail = f"above the pooled p90: ours {above_ours}, dehb {above_theirs} (p {p_tail:.2g})"
            print(f"  P(ours beats dehb) {p_beats:.2f}, Mann-Whitney p {p:.3g}; {tail}: {verdict}")
            worst = f"  worst: ours {ours.max():.4f}, dehb {theirs.max():.4f}"
            if ours.max() > theirs.max() + 1e-12:
                literal_misses.append(f"{name} @ {brackets}")
            if ("dehb_other", name, brackets) in results:
                other = _finals(results, "dehb_other", name, brackets)
                seeds = f"{args.seeds}-{2 * args.seeds - 1}"
                worst += f", dehb on seeds {seeds} {other.max():.4f}"
                if other.max() > theirs.max() + 1e-12:
                    reference_misses.append(f"{name} @ {brackets}")
            print(worst + " (printed, not a criterion)")
            if failed:
                failures.append(f"{name} @ {brackets}")
    n_rows = len(args.problems) * len(args.brackets)
    print(
        f"\nours' worst > dehb's worst on {len(literal_misses)} of {n_rows} rows"
        + (f" ({', '.join(literal_misses)})" if literal_misses else "")
    )
    if not args.no_calibration:
        print(
            f"dehb on other seeds' worst > dehb's worst on {len(reference_misses)} of {n_rows} rows"
            + (f" ({', '.join(reference_misses)})" if reference_misses else "")
        )
    return failures


def _report_async(results: Results, args: argparse.Namespace) -> list[str]:
    """Asynchronous against sequential, ours and the reference's; returns the failed rows."""
    brackets, n = min(args.brackets), args.async_seeds or args.seeds
    print(f"\n== asynchronous: 8 workers, lognormal durations, {brackets} brackets, {n} seeds ==")
    failures = []
    for name in args.problems:
        finals = {
            m: _finals(results, m, name, brackets)[:n]
            for m in ("ours", "async", "dehb", "dehb_async")
        }
        sequential, parallel = np.median(finals["ours"]), np.median(finals["async"])
        within = parallel <= 1.1 * sequential or parallel - sequential <= 0.01
        # the criterion: against the reference driven the same way
        p_beats, p = _p_beats(finals["async"], finals["dehb_async"])
        ok = p_beats >= 0.5 or p > 0.05
        print(
            f"  {name:18s} sequential {sequential:.4f} -> async {parallel:.4f} "
            f"({'within' if within else 'not within'} 10 %); dehb {np.median(finals['dehb']):.4f}"
            f" -> {np.median(finals['dehb_async']):.4f}; P(ours async beats dehb async) "
            f"{p_beats:.2f}, p {p:.3g}: {'PASS' if ok else 'FAIL'}"
        )
        if not ok:
            failures.append(f"{name} async")
    return failures


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--brackets", type=int, nargs="+", default=[30, 50])
    parser.add_argument("--problems", nargs="+", default=list(PROBLEMS), choices=list(PROBLEMS))
    parser.add_argument("--async-seeds", type=int, default=None, help="default: --seeds")
    parser.add_argument("--jobs", type=int, default=2, help="processes")
    parser.add_argument("--json", type=Path, help="also write every run's final regret here")
    parser.add_argument(
        "--no-calibration",
        action="store_true",
        help="skip the reference against itself on other seeds (halves a first run's time)",
    )
    args = parser.parse_args()
    ensure_dehb_venv()
    results = _collect(args)
    if args.json:
        args.json.write_text(
            json.dumps(
                {f"{m}|{n}|{b}": _finals(results, m, n, b).tolist() for (m, n, b) in results}
            )
        )
    print(__doc__.split("\n\n")[0])
    print(
        f"{args.seeds} seeds; regret: median / mean / p90 / worst; anytime median at 25/50/100 % of the budget"
    )
    failures = _report_sequential(results, args) + _report_async(results, args)
    print("\nbench-dehb: " + ("PASS" if not failures else "FAIL: " + ", ".join(failures)))
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
