"""`make bench` (DEHB quality): our DEHB core against the `dehb` package (0.1.2).

Multi-fidelity Branin (Kandasamy et al. 2017, BOCA), fidelity z = budget / max budget, three
rungs max/9, max/3, max, 30 brackets, mutation 0.2, crossover 0.5, >= 10 seeds each. The
regret of a run is the true (z = 1) Branin value of its final incumbent minus the optimum
0.397887. `dehb` runs in an isolated virtual environment this script creates (it pins
numpy<2 and drags dask, distributed and pyarrow), under `.cache/dehb-venv`.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace

ROOT = Path(__file__).resolve().parents[2]
VENV = ROOT / ".cache" / "dehb-venv"
MAX_BUDGET = 81
OPTIMUM = 0.397887


def branin_mf(x1: float, x2: float, z: float) -> float:
    """Multi-fidelity Branin; z = 1 is the true function (minimum 0.397887)."""
    b = 5.1 / (4 * math.pi**2) - 0.01 * (1 - z)
    c = 5 / math.pi - 0.1 * (1 - z)
    t = 1 / (8 * math.pi) + 0.05 * (1 - z)
    return (x2 - b * x1**2 + c * x1 - 6) ** 2 + 10 * (1 - t) * math.cos(x1) + 10


# the dehb side runs in its own interpreter, with the very same function
DEHB_SIDE = (
    "import math\n"
    + inspect.getsource(branin_mf).replace("x1: float, x2: float, z: float) -> float", "x1, x2, z)")
    + """
import json, sys
import ConfigSpace as CS
from dehb import DEHB
seeds, brackets, max_budget = json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
out = []
for seed in seeds:
    cs = CS.ConfigurationSpace(seed=seed)
    cs.add([CS.Float("x1", (-5.0, 10.0)), CS.Float("x2", (0.0, 15.0))])
    cost = [0.0]
    def f(config, fidelity, **kwargs):
        cost[0] += fidelity
        return {"fitness": branin_mf(config["x1"], config["x2"], fidelity / max_budget), "cost": fidelity}
    opt = DEHB(f=f, cs=cs, min_fidelity=max_budget / 9, max_fidelity=max_budget, eta=3, n_workers=1,
               mutation_factor=0.2, crossover_prob=0.5, seed=seed, output_path=sys.argv[4], log_level="ERROR")
    opt.run(brackets=brackets)
    inc = opt.vector_to_configspace(opt.inc_config)
    out.append({"seed": seed, "true": branin_mf(inc["x1"], inc["x2"], 1.0), "fbe": cost[0] / max_budget})
print(json.dumps(out))
"""
)


def ensure_dehb_venv() -> Path:
    python = VENV / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "--quiet", "dehb==0.1.2"], check=True)
    return python


def ours(seeds: list[int], brackets: int) -> list[dict[str, float]]:
    schedule = make_schedule(MAX_BUDGET, None, 3, 1)
    out = []
    for seed in seeds:
        space = to_configspace(
            {"x1": "interval(-5.0, 10.0)", "x2": "interval(0.0, 15.0)"}, seed=seed
        )
        opt = DEHB(
            space, schedule, seed, mutation_factor=0.2, crossover_prob=0.5, max_brackets=brackets
        )
        cost = 0.0
        while not opt.is_finished():
            trial = opt.ask()
            assert trial is not None
            cost += trial.budget
            c = trial.config
            opt.tell(trial.trial_id, branin_mf(c["x1"], c["x2"], trial.budget / MAX_BUDGET))
        inc = opt.incumbent()[0].config
        out.append(
            {"seed": seed, "true": branin_mf(inc["x1"], inc["x2"], 1.0), "fbe": cost / MAX_BUDGET}
        )
    return out


def _summary(name: str, runs: list[dict[str, float]]) -> str:
    regret = np.array([r["true"] - OPTIMUM for r in runs])
    fbe = np.mean([r["fbe"] for r in runs])
    return (
        f"{name}: final regret mean {regret.mean():.4f}, std {regret.std():.4f}, median "
        f"{np.median(regret):.4f}, worst {regret.max():.4f} ({len(runs)} seeds, {fbe:.1f} full budgets)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--brackets", type=int, default=30)
    args = parser.parse_args()
    seeds = list(range(args.seeds))
    python = ensure_dehb_venv()
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "dehb_side.py"
        script.write_text(DEHB_SIDE)
        result = subprocess.run(
            [str(python), str(script), json.dumps(seeds), str(args.brackets), str(MAX_BUDGET), tmp],
            check=True,
            capture_output=True,
            text=True,
        )
    theirs = json.loads(result.stdout.strip().splitlines()[-1])
    print(
        "(c) multi-fidelity Branin, 30 brackets: "
        + _summary("hpo-rs DEHB", ours(seeds, args.brackets))
    )
    print("    " + _summary("dehb 0.1.2 ", theirs))


if __name__ == "__main__":
    main()
