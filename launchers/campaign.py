"""The experiment campaign: optimisation runs per experiment cell, then evaluation trainings.

`python -m launchers.campaign --preset smoke` runs, for every selected cell (environment x
algorithm x objective x experiment), one DEHB sweep per optimisation seed through
`python -m hpo_rs ... -m` (side by side, within the preset's pools), retrains each sweep's final
incumbent on every evaluation seed at the full budget as soon as the sweep is done, trains the
baseline (base/base) on the evaluation seeds. Each training and sweep folder gets a manifest
entry (`campaign_entry.json`: cell, optimisation seed, evaluation seed, record); at the end
`python -m analysis collect` rebuilds `evaluations.csv` and `incumbents.csv` from every record
under `--out` (analysis owns the results format: `make tables RESULTS=<out>` reads the folder
itself). It knows no RL: it composes command lines, reads the sweeper's result file for the
incumbent's overrides, never a record's fields, and never imports `hpo_rs` or `analysis`.

Resumable: a finished sweep (its `campaign_done.json` marker) is skipped, an unfinished one is
resumed (`hydra.sweeper.resume=true`), a training with a record is not rerun. Several drivers
may share one `--out` (for example with different `--only`): every sweep and training folder
is locked while a driver works on it, and another driver leaves it alone. A failed training is
logged in `failures.jsonl` with its command and error, never dropped silently; the campaign
goes on and exits non-zero.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import dataclasses
import fnmatch
import functools
import itertools
import json
import logging
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra_plugins.hpo_rs_sweeper.files import (  # the sweeper's own
    SweepLockedError,
    sweep_lock,
    write_atomic,
)
from omegaconf import OmegaConf

log = logging.getLogger("campaign")

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "conf"
PRESETS = CONF / "campaign"
RECORD = "run_record.json"
DONE = "campaign_done.json"
ENTRY = "campaign_entry.json"  # the manifest entry of a folder (read by analysis)
LOCK = ".campaign.lock"  # held by the driver working on a folder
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


@dataclass
class Outcome:
    """What the campaign did, for the summary and the exit code."""

    sweeps_run: int = 0
    sweeps_skipped: int = 0
    left_to_others: int = 0  # folders another driver was working on
    trainings_run: int = 0
    trainings_skipped: int = 0
    failures: list[dict[str, Any]] = field(default_factory=list)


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
        if not (CONF / "hparams" / f"{env}_{algo}.yaml").is_file():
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


def _task_command(overrides: Iterable[str], multirun: bool = False) -> list[str]:
    return [sys.executable, "-m", "hpo_rs", *overrides, *(["-m"] if multirun else [])]


class Children:
    """The campaign's running subprocesses (sweep drivers, trainings), to stop them together.

    A SIGINT or SIGTERM to the campaign is passed on as SIGTERM: each sweep driver then
    journals a stop and cancels its local jobs, so a rerun resumes every sweep.
    """

    def __init__(self) -> None:
        self.running: set[subprocess.Popen[str]] = set()
        self.stopping: str | None = None
        self.lock = threading.Lock()

    def run(self, command: list[str], log_path: Path) -> int:
        """Run `command` with its output appended to `log_path`; its exit status."""
        log_path.parent.mkdir(parents=True, exist_ok=True)
        env = {**os.environ, "HYDRA_FULL_ERROR": "1"}
        with log_path.open("a") as handle:  # a restart appends: the earlier run's end stays
            handle.write(f"=== {time.strftime('%Y-%m-%d %H:%M:%S')}: {' '.join(command)}\n")
            handle.flush()
            with self.lock:
                if self.stopping:
                    return -signal.SIGTERM
                proc = subprocess.Popen(
                    command, cwd=ROOT, stdout=handle, stderr=subprocess.STDOUT, text=True, env=env
                )
                self.running.add(proc)
            try:
                return proc.wait()
            finally:
                with self.lock:
                    self.running.discard(proc)

    def stop(self, signum: int, frame: Any) -> None:
        """Signal handler: pass SIGTERM on to every child; start nothing more."""
        name = signal.Signals(signum).name
        with self.lock:
            self.stopping = name
            children = list(self.running)
        log.warning("%s: stopping %d running sweep(s) and training(s)", name, len(children))
        for proc in children:
            proc.send_signal(signal.SIGTERM)


ARRAY_POLL_S = 10.0  # how often a re-attached array is looked at


def wait_for_arrays_left_running(group_dir: Path) -> bool:
    """Wait for SLURM arrays of this folder that a stopped driver left queued or running.

    Their ids are the folder names submitit keeps beside the trainings
    (`.submitit/<array>_<task>`); `squeue` says which are still alive. Submitting the array
    again instead would train each seed twice into the same folder. True if there was one.
    """
    ids = sorted({p.name.split("_")[0] for p in (group_dir / ".submitit").glob("[0-9]*_[0-9]*")})
    waited = False
    while shutil.which("squeue") and (alive := [i for i in ids if _queued(i)]):
        waited, ids = True, alive
        time.sleep(ARRAY_POLL_S)
    return waited


def _queued(job_id: str) -> bool:
    """Whether SLURM still has the job queued or running (an unknown id is long gone)."""
    listed = subprocess.run(
        ["squeue", "--noheader", "--format=%i", f"--jobs={job_id}"],
        capture_output=True,
        text=True,
        check=False,
    )
    return listed.returncode == 0 and bool(listed.stdout.strip())


def _tail(path: Path, n: int = 20) -> str:
    return "\n".join(path.read_text(errors="replace").splitlines()[-n:]) if path.is_file() else ""


class Campaign:
    """Runs a preset's cells into `out`, resumably."""

    def __init__(self, preset: Preset, out: Path, selected: list[Cell]) -> None:
        self.preset = preset
        self.out = out
        self.cells = selected
        self.outcome = Outcome()
        self.lock = threading.Lock()  # tasks run in threads: counters and lists under it
        self.children = Children()

    def sweep_dir(self, cell: Cell, seed: int) -> Path:
        """Where the optimisation run with `seed` of `cell` lives."""
        return self.out / "sweeps" / cell.folder / f"run_{seed}"

    @contextlib.contextmanager
    def claim(self, folder: Path) -> Iterator[bool]:
        """Hold `folder` for this driver while it works there; False: another driver does."""
        with contextlib.ExitStack() as stack:
            try:
                stack.enter_context(sweep_lock(folder, LOCK))
            except SweepLockedError as err:
                log.info("left to another driver: %s", err)
                with self.lock:
                    self.outcome.left_to_others += 1
                yield False
                return
            yield True

    def sweep(self, cell: Cell, seed: int) -> Path | None:
        """Run (or resume, or skip) one optimisation run; its sweep dir, or None.

        None: it failed, or another driver runs it (and then its evaluations too).
        """
        folder = self.sweep_dir(cell, seed)
        if (folder / DONE).is_file():
            with self.lock:
                self.outcome.sweeps_skipped += 1
            return folder
        with self.claim(folder) as mine:
            return self._run_sweep(cell, seed, folder) if mine else None

    def _run_sweep(self, cell: Cell, seed: int, folder: Path) -> Path | None:
        if (folder / DONE).is_file():  # finished by another driver just before we claimed it
            return folder
        write_atomic(folder / ENTRY, json.dumps(cell.entry("sweep", seed, None)))
        resume = (folder / "sweeper_events.jsonl").is_file()
        command = _task_command(
            [
                *cell.overrides(self.preset.budget),
                *self.preset.overrides,
                f"hydra/launcher={self.preset.launcher}",
                f"{WORKERS}{self.sweep_slots()}",
                *(o for o in self.preset.sweep_overrides if not o.startswith(WORKERS)),
                f"hydra.sweeper.seed={seed}",
                f"hydra.sweep.dir={folder}",
                *(["hydra.sweeper.resume=true"] if resume else []),
            ],
            multirun=True,
        )
        log.info(
            "%s sweep %s run %d: %s", "resuming" if resume else "starting", cell.label, seed, folder
        )
        start = time.time()
        status = self.children.run(command, folder.parent / f"run_{seed}.log")
        if self.children.stopping:
            return None  # interrupted: resumed by the next run, not a failure
        with self.lock:
            self.outcome.sweeps_run += 1
        results = folder / "optimization_results.yaml"
        if status != 0 or not results.is_file():
            self._fail("sweep", cell, seed, None, command, folder.parent / f"run_{seed}.log")
            return None
        write_atomic(
            folder / DONE,
            json.dumps({"finished_at": time.time(), "wall_s": time.time() - start}),
        )
        return folder

    def incumbent_overrides(self, sweep_dir: Path) -> list[str]:
        """The final incumbent's overrides (its searched and random values), at the full budget."""
        results = OmegaConf.to_container(OmegaConf.load(sweep_dir / "optimization_results.yaml"))
        assert isinstance(results, dict)
        fidelity = OmegaConf.load(sweep_dir / "multirun.yaml").hydra.sweeper.fidelity.key
        return [o for o in results["overrides"] if o.split("=", 1)[0] not in (fidelity, "seed")]

    def evaluation_trainings(
        self, cell: Cell, opt_seed: int | None, incumbent: list[str]
    ) -> list[Training]:
        """The evaluation trainings of one optimisation run (or of the baseline: None)."""
        base = [*cell.overrides(self.preset.budget), *self.preset.overrides]
        base += list(self.preset.training_overrides)
        run = "baseline" if opt_seed is None else f"run_{opt_seed}"
        group_dir = self.out / "evaluations" / cell.folder / run
        overrides = [*[o for o in base if not o.startswith("search=")], *incumbent]
        return [
            Training(cell, opt_seed, eval_seed, overrides, group_dir)
            for eval_seed in self.preset.evaluation_seeds
        ]

    def train(self, training: Training) -> None:
        """One evaluation training in a subprocess of this machine.

        Unless another driver holds its folder, or finished it meanwhile.
        """
        with self.claim(training.run_dir) as mine:
            if mine and not training.record.is_file():
                self._train(training)

    def _train(self, training: Training) -> None:
        command = _task_command(
            [
                *training.overrides,
                f"seed={training.evaluation_seed}",
                f"hydra.run.dir={training.run_dir}",
            ]
        )
        status = self.children.run(command, training.run_dir / "training.log")
        if self.children.stopping:
            return
        with self.lock:
            self.outcome.trainings_run += 1
        if status != 0 or not training.record.is_file():
            self._fail_training(training, command, training.run_dir / "training.log")

    def train_array(self, group: list[Training]) -> None:
        """An optimisation run's evaluation trainings as one job array of the launcher.

        One Hydra multirun over the evaluation seeds (the basic sweeper), so the launcher
        (hydra-submitit-launcher) submits them as one SLURM array with its time limit and
        resources; each seed writes into its own `seed_<s>` folder, as locally.
        """
        with self.claim(group[0].group_dir) as mine:
            if mine and wait_for_arrays_left_running(group[0].group_dir):
                log.info("re-attached to the array a stopped driver left in %s", group[0].group_dir)
            pending = [t for t in group if not t.record.is_file()]
            if mine and pending:
                self._train_array(pending)

    def _train_array(self, group: list[Training]) -> None:
        first = group[0]
        command = _task_command(
            [
                *first.overrides,
                "seed=" + ",".join(str(t.evaluation_seed) for t in group),
                "hydra/sweeper=basic",
                "sweeper_inputs=none",
                f"hydra/launcher={self.preset.launcher}",
                f"hydra.sweep.dir={first.group_dir}",
                "hydra.sweep.subdir=seed_${seed}",
            ],
            multirun=True,
        )
        log_path = first.group_dir / f"array_{int(time.time())}.log"
        self.children.run(command, log_path)
        if self.children.stopping:
            return
        with self.lock:
            self.outcome.trainings_run += len(group)
        for training in group:
            if not training.record.is_file():
                self._fail_training(training, command, log_path)

    def _fail_training(self, training: Training, command: list[str], log_path: Path) -> None:
        self._fail(
            "training",
            training.cell,
            training.optimisation_seed,
            training.evaluation_seed,
            command,
            log_path,
        )

    def _fail(
        self,
        kind: str,
        cell: Cell,
        opt_seed: int | None,
        eval_seed: int | None,
        command: list[str],
        log_path: Path,
    ) -> None:
        failure = {
            "time": time.time(),
            "kind": kind,
            "cell": cell.label,
            "optimisation_seed": opt_seed,
            "evaluation_seed": eval_seed,
            "command": command,
            "log": str(log_path),
            "log_tail": _tail(log_path),
        }
        with self.lock, (self.out / "failures.jsonl").open("a") as handle:
            self.outcome.failures.append(failure)
            handle.write(json.dumps(failure) + "\n")
        log.error("%s failed: %s (see %s)", kind, cell.label, log_path)

    def pool(self, cell: Cell) -> str:
        """The pool a cell's jobs count against."""
        trainer = OmegaConf.load(CONF / "env" / f"{cell.env}.yaml").trainer
        return "gpu" if self.preset.launcher == "slurm_gpu" and trainer == "brax" else "cpu"

    def capacity(self) -> dict[str, float]:
        """Jobs in flight per pool: the preset's, else the cores locally, else no limit."""
        local = float(self.preset.workers or os.cpu_count() or 1)
        default = local if self.preset.launcher == "local" else math.inf
        return {pool: float(n) if n else default for pool, n in self.preset.pools.items()}

    def _sweep_task(self, cell: Cell, seed: int, slots: int) -> Task:
        def run() -> list[Task]:
            folder = self.sweep(cell, seed)
            if folder is None:
                return []
            return self._training_tasks(
                self.evaluation_trainings(cell, seed, self.incumbent_overrides(folder))
            )

        return Task(
            f"sweep {cell.label} run {seed}",
            "sweep",
            self.pool(cell),
            slots,
            expected_hours(cell, self.preset),
            run,
        )

    def _training_tasks(self, trainings: list[Training]) -> list[Task]:
        """Trainings to run: one task each locally, one array per group on a cluster."""
        for training in trainings:
            training.write_entry()
        pending = [t for t in trainings if not t.record.is_file()]  # resume: records are final
        with self.lock:
            self.outcome.trainings_skipped += len(trainings) - len(pending)
        if not pending:
            return []
        pool = self.pool(pending[0].cell)
        if self.preset.launcher == "local":
            return [
                Task(
                    f"training {t.cell.label} {t.run_dir.parent.name} seed {t.evaluation_seed}",
                    "training",
                    pool,
                    1,
                    math.inf,
                    functools.partial(self._train_task, t),
                )
                for t in pending
            ]
        return [
            Task(
                f"array {pending[0].group_dir}",
                "training",
                pool,
                len(pending),
                math.inf,
                functools.partial(self._array_task, pending),
            )
        ]

    def _train_task(self, training: Training) -> list[Task]:
        self.train(training)
        return []

    def _array_task(self, group: list[Training]) -> list[Task]:
        self.train_array(group)
        return []

    def run(self) -> Outcome:
        """Every sweep side by side within the pools, then the table.

        Longest expected sweep first (the critical path); each optimisation run's evaluation
        trainings as soon as its sweep is done; the baselines' at once.
        """
        self.out.mkdir(parents=True, exist_ok=True)
        write_atomic(
            self.out / "campaign.yaml", OmegaConf.to_yaml(OmegaConf.structured(self.preset))
        )
        tasks: list[Task] = []
        for cell in self.cells:
            if cell.experiment == "base/base":
                tasks += self._training_tasks(self.evaluation_trainings(cell, None, []))
            else:
                slots = self.sweep_slots()
                tasks += [self._sweep_task(cell, s, slots) for s in self.preset.optimisation_seeds]
        run_side_by_side(tasks, self.capacity(), self.preset.max_sweeps)
        self.collect()
        return self.outcome

    def collect(self) -> None:
        """Rebuild the tables from every record under `out` (analysis owns their format)."""
        command = [sys.executable, "-m", "analysis", "collect", "--input", str(self.out)]
        log_path = self.out / "collect.log"
        if self.children.run(command, log_path) != 0 and not self.children.stopping:
            log.error("the tables could not be rebuilt: %s", _tail(log_path, 5))
            self.outcome.failures.append({"kind": "tables", "log": str(log_path)})

    def sweep_slots(self) -> int:
        """Jobs each sweep keeps in flight: `hydra.sweeper.n_workers` if the preset sets it."""
        for override in self.preset.sweep_overrides:
            if override.startswith(WORKERS):
                return int(override.removeprefix(WORKERS))
        return self.preset.sweep_workers


@dataclass(frozen=True)
class Task:
    """A unit of the campaign's schedule: it holds `slots` jobs of `pool` while it runs."""

    name: str
    kind: str  # sweep | training
    pool: str
    slots: int
    priority: float  # higher first: trainings (inf), then sweeps by expected hours
    run: Callable[[], list[Task]]  # runs it; returns the tasks it makes ready


class Scheduler:
    """Which task starts next: the one rule for the real driver and for the simulation.

    Highest priority first, as soon as its pool has room (a task bigger than its whole pool
    runs alone in it), at most `max_sweeps` sweeps at once; a finished task frees its slots
    and adds the tasks it made ready.
    """

    def __init__(self, tasks: list[Task], capacity: dict[str, float], max_sweeps: int) -> None:
        self.queue = sorted(tasks, key=lambda t: -t.priority)
        self.free = dict(capacity)
        self.max_sweeps = max_sweeps
        self.running: list[Task] = []

    def start(self) -> list[Task]:
        """The tasks that start now (taken from the queue, their slots taken)."""
        started = []
        for task in list(self.queue):
            n_sweeps = sum(t.kind == "sweep" for t in self.running)
            if task.kind == "sweep" and self.max_sweeps and n_sweeps >= self.max_sweeps:
                continue
            alone = not any(t.pool == task.pool for t in self.running)
            if self.free[task.pool] >= task.slots or alone:
                self.queue.remove(task)
                self.free[task.pool] -= task.slots
                self.running.append(task)
                started.append(task)
        return started

    def finish(self, task: Task, ready: list[Task]) -> None:
        """`task` ended and made `ready` runnable."""
        self.running.remove(task)
        self.free[task.pool] += task.slots
        self.queue = sorted([*self.queue, *ready], key=lambda t: -t.priority)

    @property
    def done(self) -> bool:
        """Nothing queued, nothing running."""
        return not self.queue and not self.running


def run_side_by_side(tasks: list[Task], capacity: dict[str, float], max_sweeps: int) -> None:
    """Run tasks in threads as the Scheduler says; the driver itself only waits."""
    scheduler = Scheduler(tasks, capacity, max_sweeps)
    running: dict[concurrent.futures.Future[list[Task]], Task] = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=256) as executor:
        while not scheduler.done:
            for task in scheduler.start():
                running[executor.submit(task.run)] = task
                free = scheduler.free[task.pool]
                log.info("started %s (%s pool: %g free)", task.name, task.pool, free)
            done, _ = concurrent.futures.wait(
                running, return_when=concurrent.futures.FIRST_COMPLETED
            )
            for future in done:
                scheduler.finish(running.pop(future), future.result())


def per_pair(table: Any, cell: Cell, default: Any = None) -> Any:
    """A per-(env, algo) entry of the config: `<env>_<algo>`, `<env>`, `<algo>`, `default`."""
    keys = (f"{cell.env}_{cell.algo}", cell.env, cell.algo, "default")
    return next((table[k] for k in keys if k in table), default)


def expected_hours(cell: Cell, preset: Preset) -> float:
    """A sweep's expected wall hours, used for the order only.

    From the baseline's training steps at the budget's scale, the brackets' full-budget
    equivalents, the seeds, `job_resources.steps_per_s` (conf/config.yaml) and the sweep's
    workers, read from the raw config files (the campaign composes nothing).
    """
    hparams = OmegaConf.load(CONF / "hparams" / f"{cell.env}_{cell.algo}.yaml")
    budget = OmegaConf.load(CONF / "budget" / f"{preset.budget}.yaml")
    resources = OmegaConf.load(CONF / "config.yaml").job_resources
    scale = float(per_pair(budget.step_scale, cell, 1.0))
    rate = float(per_pair(resources.steps_per_s, cell, 1.0))
    brackets = int(budget.brackets[cell.algo])
    full_budgets = 8 / 3 * brackets  # a cycle of 3 brackets is 8 full budgets (eta 3)
    steps = float(hparams.training_steps) * scale * full_budgets * len(budget.seeds)
    return steps / rate / 3600 / preset.sweep_workers


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the command line, run the campaign, print a summary; non-zero on failures."""
    parser = argparse.ArgumentParser(prog="python -m launchers.campaign", description=__doc__)
    parser.add_argument("--preset", default="smoke", help="conf/campaign/<name>.yaml or a path")
    parser.add_argument("--out", type=Path, default=Path("outputs/campaign"))
    parser.add_argument(
        "--only", action="append", default=[], help="glob over env/algo/objective/hpo/rpo"
    )
    parser.add_argument(
        "--exclude", action="append", default=[], help="glob over env/algo/objective/hpo/rpo"
    )
    parser.add_argument("--dry-run", action="store_true", help="list the cells and stop")
    parser.add_argument(
        "--simulate",
        metavar="cpu=N,gpu=M",
        help="with --dry-run: simulate the whole campaign on a cluster with these job slots",
    )
    parser.add_argument("set", nargs="*", help="preset overrides, key=value (OmegaConf dotlist)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s] %(message)s")
    try:
        preset = load_preset(args.preset, args.set)
        selected = cells(preset, args.only, args.exclude)
    except CampaignError as err:
        parser.error(str(err))
    n_opt = sum(c.experiment != "base/base" for c in selected) * len(preset.optimisation_seeds)
    n_train = sum(
        (1 if c.experiment == "base/base" else len(preset.optimisation_seeds)) for c in selected
    ) * len(preset.evaluation_seeds)
    lines = [f"campaign {preset.name}: {len(selected)} cells, {n_opt} sweeps, {n_train} trainings"]
    lines += [
        f"  {cell.label}"
        + (
            ""
            if cell.experiment == "base/base"
            else f"  (~{expected_hours(cell, preset):.1f} h a sweep, "
            f"{preset.sweep_workers} worker(s))"
        )
        for cell in selected
    ]
    sys.stdout.write("\n".join(lines) + "\n")
    if args.simulate and not args.dry_run:
        parser.error("--simulate goes with --dry-run")
    if args.simulate:
        from launchers.simulation import parse_pools, simulate

        try:
            report, _ = simulate(preset, selected, parse_pools(args.simulate))
        except CampaignError as err:
            parser.error(str(err))
        sys.stdout.write(report + "\n")
    if args.dry_run:
        return 0
    campaign = Campaign(preset, args.out, selected)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, campaign.children.stop)
    outcome = campaign.run()
    if campaign.children.stopping:
        sys.stdout.write(
            f"campaign {preset.name} stopped by {campaign.children.stopping}: its sweeps "
            "journaled where they were; rerun the same command to resume\n"
        )
        return 130
    sys.stdout.write(
        f"campaign {preset.name} in {args.out}: sweeps {outcome.sweeps_run} run, "
        f"{outcome.sweeps_skipped} already done; trainings {outcome.trainings_run} run, "
        f"{outcome.trainings_skipped} already done; {outcome.left_to_others} folder(s) left to "
        f"another driver; {len(outcome.failures)} failed (failures.jsonl); tables from every "
        f"record under {args.out}: {args.out / 'evaluations.csv'}\n"
    )
    return 1 if outcome.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
