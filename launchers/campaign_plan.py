"""What a campaign runs: its preset, its experiment cells and their evaluation trainings.

Pure planning from the config files (`conf/campaign`, `conf/hparams`, `conf/budget`,
`conf/reward_scaling`): no process starts here. The driver (`launchers.campaign`) and the
dry-run simulation (`launchers.simulation`) both plan through it.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import itertools
import json
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra_plugins.hpo_rs_sweeper.files import write_atomic  # the sweeper's own
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "conf"
PRESETS = CONF / "campaign"
RECORD = "run_record.json"
ENTRY = "campaign_entry.json"  # the manifest entry of a folder (read by analysis)
WORKERS = "hydra.sweeper.n_workers="  # a sweep's jobs in flight: what it holds of its pool

EXPERIMENTS: dict[str, str] = {
    "base/base": "none",
    "base/dehb": "rpo",
    "dehb/base": "hpo",
    "dehb/rs": "combined_rs",
    "dehb/dehb": "combined",
}
"""Experiment (hpo/rpo, the paper's labels) -> the `search` option of its sweeps."""


class CampaignError(ValueError):
    """A campaign preset or selection is invalid; the message names the key."""


@dataclass(frozen=True)
class Preset:
    """What a campaign runs (conf/campaign/<name>.yaml)."""

    name: str
    environments: tuple[str, ...]
    algorithms: tuple[str, ...]
    objectives: tuple[str, ...]
    experiments: tuple[str, ...]
    optimisation_seeds: tuple[int, ...]
    evaluation_seeds: tuple[int, ...]
    budget: str
    overrides: tuple[str, ...] = ()  # for every job (sweeps and trainings)
    sweep_overrides: tuple[str, ...] = ()  # for the sweeps only (limits, workers, launcher)
    training_overrides: tuple[str, ...] = ()  # for the evaluation trainings only
    workers: int = 0  # local launcher: jobs at once when pools.cpu is 0; 0: one per core
    launcher: str = "local"  # conf/hydra/launcher/<name>: local, slurm, slurm_gpu, ...
    # Jobs in flight at once per pool (sweep workers and evaluation trainings count); 0: the
    # cores with the local launcher, no limit on a cluster (its scheduler queues). Brax
    # cells use the gpu pool with slurm_gpu, every other job the cpu pool.
    pools: dict[str, int] = field(default_factory=lambda: {"cpu": 0, "gpu": 0})
    max_sweeps: int = 0  # sweeps side by side; 0: as many as the pools allow
    sweep_workers: int = 1  # each sweep's jobs in flight (hydra.sweeper.n_workers)
    # reward scalings of the optimised cells that have them (Brax SAC: conf/reward_scaling);
    # the first is the main results', every other one a cell of its own (Table 4)
    scalings: tuple[str, ...] = ("explicit",)
    # cells left out (globs over `env/algo/objective/hpo/rpo[/scaling]`, as `--exclude`)
    exclude: tuple[str, ...] = ()


@dataclass(frozen=True)
class Cell:
    """One experiment cell."""

    env: str
    algo: str
    objective: str
    experiment: str
    scaling: str | None = None  # a reward scaling other than the main results' (Table 4)

    @property
    def hpo(self) -> str:
        """The paper's hpo label (base | dehb)."""
        return self.experiment.split("/")[0]

    @property
    def rpo(self) -> str:
        """The paper's rpo label (base | dehb | rs)."""
        return self.experiment.split("/")[1]

    @property
    def label(self) -> str:
        """`env/algo/objective/hpo/rpo[/scaling]`, what `--only` globs match."""
        label = f"{self.env}/{self.algo}/{self.objective}/{self.experiment}"
        return f"{label}/{self.scaling}" if self.scaling else label

    @property
    def folder(self) -> str:
        """A folder name for the cell."""
        folder = f"{self.env}_{self.algo}_{self.objective}_{self.hpo}-{self.rpo}"
        return f"{folder}_{self.scaling}" if self.scaling else folder

    def entry(self, kind: str, opt_seed: int | None, eval_seed: int | None) -> dict[str, Any]:
        """A manifest entry: which cell, run and seed a folder belongs to."""
        return {
            "kind": kind,
            "environment": self.env,
            "algorithm": self.algo,
            "objective": self.objective,
            "hpo": self.hpo,
            "rpo": self.rpo,
            "optimisation_seed": opt_seed,
            "evaluation_seed": eval_seed,
            "record": RECORD,
        }

    def overrides(self, budget: str) -> list[str]:
        """The task overrides every job of this cell shares."""
        return [
            f"env={self.env}",
            f"algo={self.algo}",
            f"objective={self.objective}",
            f"search={EXPERIMENTS[self.experiment]}",
            f"budget={budget}",
            *([f"scaling={self.scaling}"] if self.scaling else []),
        ]


@dataclass
class Training:
    """One evaluation training: its overrides, where it writes, and its table keys."""

    cell: Cell
    optimisation_seed: int | None  # None: the baseline
    evaluation_seed: int
    overrides: list[str]  # all but the seed and the output folder
    group_dir: Path  # the optimisation run's (or the baseline's) folder of trainings

    @property
    def run_dir(self) -> Path:
        """Where the training writes (one folder per evaluation seed)."""
        return self.group_dir / f"seed_{self.evaluation_seed}"

    @property
    def record(self) -> Path:
        """The run record the training writes."""
        return self.run_dir / RECORD

    def write_entry(self) -> None:
        """Its manifest entry, before it runs (analysis finds the record through it)."""
        if not (self.run_dir / ENTRY).is_file():
            entry = self.cell.entry("training", self.optimisation_seed, self.evaluation_seed)
            write_atomic(self.run_dir / ENTRY, json.dumps(entry))


def load_preset(name_or_path: str, overrides: Sequence[str] = ()) -> Preset:
    """A preset by name (conf/campaign/<name>.yaml) or path, with `key=value` overrides.

    Raises:
        CampaignError: for an unknown preset, key or value.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = PRESETS / f"{name_or_path}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in PRESETS.glob("*.yaml"))
        raise CampaignError(f"no campaign preset {name_or_path!r}; known: {', '.join(known)}")
    conf = OmegaConf.merge(OmegaConf.load(path), OmegaConf.from_dotlist(list(overrides)))
    raw = OmegaConf.to_container(conf, resolve=True)
    assert isinstance(raw, dict)
    fields = {f.name: f for f in dataclasses.fields(Preset)}
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        raise CampaignError(f"unknown campaign key(s) {unknown}; allowed: {sorted(fields)}")
    values: dict[str, Any] = {}
    for name, value in raw.items():
        values[str(name)] = tuple(value) if isinstance(value, list) else value
    if "pools" in values:
        values["pools"] = _pools(values["pools"])
    try:
        preset = Preset(**values)
    except TypeError as err:
        raise CampaignError(f"campaign preset {path}: {err}") from err
    bad = sorted(set(preset.experiments) - set(EXPERIMENTS))
    if bad:
        raise CampaignError(
            f"unknown experiment(s) {bad} in `experiments`; allowed: {', '.join(EXPERIMENTS)}"
        )
    launchers = sorted(
        {p.stem for p in (CONF / "hydra" / "launcher").glob("*.yaml")}
        | {"submitit_local", "submitit_slurm"}
    )
    if preset.launcher not in launchers:
        raise CampaignError(
            f"unknown `launcher` {preset.launcher!r}; allowed: {', '.join(launchers)}"
        )
    _check_sizes(preset)
    known = sorted(p.stem for p in (CONF / "scaling").glob("*.yaml"))
    if not preset.scalings or set(preset.scalings) - set(known) or preset.scalings[0] != "explicit":
        raise CampaignError(
            f"`scalings` is {list(preset.scalings)}; allowed: {', '.join(known)}, explicit "
            "first (the main results' scaling, as in the paper)"
        )
    if any(e != "base/base" for e in preset.experiments) and not preset.optimisation_seeds:
        raise CampaignError("`optimisation_seeds` is empty but the preset has optimisations")
    return preset


def _check_sizes(preset: Preset) -> None:
    for key in ("environments", "algorithms", "objectives", "evaluation_seeds"):
        if not getattr(preset, key):
            raise CampaignError(f"`{key}` is empty")
    for key in ("max_sweeps", "workers"):
        if getattr(preset, key) < 0:
            raise CampaignError(f"`{key}` is {getattr(preset, key)}; it must be >= 0")
    if preset.sweep_workers < 1:
        raise CampaignError(f"`sweep_workers` is {preset.sweep_workers}; it must be >= 1")


def _pools(pools: Any) -> dict[str, int]:
    if not isinstance(pools, dict) or set(pools) - {"cpu", "gpu"}:
        raise CampaignError(f"`pools` is {pools!r}; allowed keys: cpu, gpu")
    return {"cpu": 0, "gpu": 0, **{k: _max_jobs(k, v) for k, v in pools.items()}}


def _max_jobs(pool: str, value: Any) -> int:
    jobs = value.get("max_jobs") if isinstance(value, dict) else None
    if not isinstance(jobs, int) or jobs < 0 or set(value) != {"max_jobs"}:
        raise CampaignError(f"`pools.{pool}` is {value!r}; give {{max_jobs: <int >= 0>}}")
    return jobs


def cells(preset: Preset, only: Sequence[str] = (), exclude: Sequence[str] = ()) -> list[Cell]:
    """The preset's cells that the study runs (an (env, algo) baseline exists).

    `only` and `exclude` are globs over `env/algo/objective/hpo/rpo`.
    """
    out = []
    for env, algo, objective, experiment in itertools.product(
        preset.environments, preset.algorithms, preset.objectives, preset.experiments
    ):
        if not runs_pair(env, algo):
            continue  # e.g. Wipe with PPO: not part of the study
        for cell in _with_scalings(Cell(env, algo, objective, experiment), preset.scalings):
            if only and not any(fnmatch.fnmatch(cell.label, pattern) for pattern in only):
                continue
            if any(fnmatch.fnmatch(cell.label, p) for p in (*preset.exclude, *exclude)):
                continue
            out.append(cell)
    if not out:
        raise CampaignError(
            f"no experiment cell selected (--only {list(only)}, --exclude {list(exclude)})"
        )
    return out


def runs_pair(env: str, algo: str) -> bool:
    """Whether a campaign runs (env, algo).

    A paper env runs with the algorithms it has a baseline for (conf/hparams/<env>_<algo>.yaml;
    the study ran Wipe with SAC only); any env without presets of its own (env=gymnasium with
    its id in the preset's `overrides`, a user's env) runs with both, on the library defaults.
    """
    presets = list((CONF / "hparams").glob(f"{env}_*.yaml"))
    return not presets or (CONF / "hparams" / f"{env}_{algo}.yaml").is_file()


def _with_scalings(cell: Cell, scalings: Sequence[str]) -> list[Cell]:
    """The cell, and one more per further scaling where its (env, algo) has that scaling."""
    folder = CONF / "reward_scaling"
    extra = [
        dataclasses.replace(cell, scaling=name)
        for name in scalings[1:]
        if cell.experiment != "base/base"
        and (folder / f"{cell.env}_{cell.algo}_{name}.yaml").is_file()
    ]
    return [cell, *extra]


def pool_of(cell: Cell, preset: Preset) -> str:
    """The pool a cell's jobs count against: Brax cells' is `gpu` with `slurm_gpu`."""
    trainer = OmegaConf.load(CONF / "env" / f"{cell.env}.yaml").trainer
    return "gpu" if preset.launcher == "slurm_gpu" and trainer == "brax" else "cpu"


def task_command(overrides: Iterable[str], multirun: bool = False) -> list[str]:
    """The `python -m hpo_rs` command line of a training (`multirun`: of a sweep)."""
    return [sys.executable, "-m", "hpo_rs", *overrides, *(["-m"] if multirun else [])]


def per_pair(table: Any, cell: Cell, default: Any = None) -> Any:
    """A per-(env, algo) entry of the config: `<env>_<algo>`, `<env>`, `<algo>`, `default`."""
    keys = (f"{cell.env}_{cell.algo}", cell.env, cell.algo, "default")
    return next((table[k] for k in keys if k in table), default)


def expected_hours(cell: Cell, preset: Preset) -> float:
    """A sweep's expected wall hours, used for the order only.

    From the baseline's training steps at the budget's scale, the brackets' full-budget
    equivalents and the seeds (`conf/sweep_budget`), `job_resources.steps_per_s`
    (conf/config.yaml) and the sweep's workers, read from the raw config files (the campaign
    composes nothing).
    """
    baseline = CONF / "hparams" / f"{cell.env}_{cell.algo}.yaml"
    defaults = OmegaConf.load(CONF / "algo" / f"{cell.algo}.yaml")  # an env without a preset
    hparams = OmegaConf.merge(defaults, OmegaConf.load(baseline) if baseline.is_file() else {})
    budget = OmegaConf.load(CONF / "budget" / f"{preset.budget}.yaml")
    sweep_budget = OmegaConf.load(CONF / "sweep_budget" / f"{preset.budget}.yaml")
    resources = OmegaConf.load(CONF / "config.yaml").job_resources
    scale = float(per_pair(budget.step_scale, cell, 1.0))
    rate = float(per_pair(resources.steps_per_s, cell, 1.0))
    brackets = int(sweep_budget.brackets[cell.algo])
    full_budgets = 8 / 3 * brackets  # a cycle of 3 brackets is 8 full budgets (eta 3)
    steps = float(hparams.training_steps) * scale * full_budgets * len(sweep_budget.seeds)
    return steps / rate / 3600 / preset.sweep_workers
