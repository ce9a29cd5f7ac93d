"""Run a planned sweep: validate, write the plan, take the lock, resume or start, report.

The only place that wires the parts together: the typed config, the plan, the task's own
check, the backend for the launcher, the loop, the signals.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import logging
import re
import shlex
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hydra_plugins.hpo_rs_sweeper._backends import (
    Backend,
    LauncherBackend,
    SubmititBackend,
    is_submitit_launcher,
)
from hydra_plugins.hpo_rs_sweeper._events import EVENTS, Journal
from hydra_plugins.hpo_rs_sweeper._files import HeldLock, sweep_lock, write_atomic
from hydra_plugins.hpo_rs_sweeper._loop import DriverStopped, StopNow, SweepLoop
from hydra_plugins.hpo_rs_sweeper._pack import load_function
from hydra_plugins.hpo_rs_sweeper._plan import (
    SweepPlan,
    plan,
    seed_override,
    trial_overrides,
    trial_seeds,
)
from hydra_plugins.hpo_rs_sweeper._pool import WARM_FOLDER, WarmBackend
from hydra_plugins.hpo_rs_sweeper._records import TRIALS
from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace
from hydra_plugins.hpo_rs_sweeper.config import typed_conf
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

SPACE_FILE = "search_space.json"


def resume_command(sweep_dir: Path) -> str:
    """The command line that continues this sweep (the same one, resumed, in its folder)."""
    folder = str(sweep_dir)
    if not re.fullmatch(r"[\w./+~@:-]+", folder):  # quoted for Hydra's grammar, then the shell's
        folder = "'" + folder.replace("\\", "\\\\").replace("'", "\\'") + "'"
    extra = ["hydra.sweeper.resume=true", f"hydra.sweep.dir={folder}"]
    args = [a for a in sys.argv[1:] if a.split("=", 1)[0] not in {e.split("=")[0] for e in extra}]
    return " ".join(shlex.quote(a) for a in [sys.executable, sys.argv[0], *args, *extra])


@contextlib.contextmanager
def _signals_stop(loop: SweepLoop) -> Iterator[None]:
    """SIGINT and SIGTERM ask the loop to stop cleanly; a second one stops it at once."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def request_stop(signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        if loop.stop_requested is not None:
            raise StopNow(
                f"stopped at once by a second {name}: the journal holds everything up to "
                "here; jobs in flight may run again on resume (hydra.sweeper.resume=true)"
            )
        loop.request_stop(name)
        log.warning("%s: stopping after the current step (send it again to stop at once)", name)

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def check_pack_function(name: str | None) -> None:
    """Import the task's pack function (`hydra.sweeper.pack.function`), as every packed job will.

    A wrong name is then one error before any job, not a sweep of failed jobs.
    """
    if name is None:
        return
    try:
        load_function(name)
    except (ImportError, AttributeError, ValueError) as err:
        raise ValueError(f"`hydra.sweeper.pack.function`: cannot import {name!r}: {err}") from err


def validate_task(sweep: SweepPlan, compose: Callable[[list[str]], DictConfig]) -> None:
    """Call the task's own check (`hydra.sweeper.validate_task`) on the first trial's config.

    The sweeper imports nothing of the task: the task names the callable in its config. Its
    exception ends the sweep before any job starts, with a note saying where it came from.
    """
    target = sweep.conf.validate_task
    if target is None:
        return
    module, _, name = target.partition(":")
    try:
        check = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"`hydra.sweeper.validate_task`: cannot import {target!r}: {err}") from err
    trial = sweep.new_optimizer().ask()
    assert trial is not None
    seed = seed_override(sweep.conf, trial_seeds(sweep.conf)[0])
    config = compose([*sweep.fixed, *trial_overrides(trial, sweep.conf), seed])
    try:
        check(config)
    except Exception as err:
        err.add_note(
            f"raised by hydra.sweeper.validate_task={target} on the first trial's config "
            "(the fixed overrides plus its own); no job was started"
        )
        raise


def _journaled_warm_start(sweep_dir: Path, conf: Any) -> list[dict[str, Any]] | None:
    """The warm start a resumed sweep began with, where it names the same sources.

    None where there is none (other sources are then read, and the header check refuses
    the resume, naming `warm_start_sources`).
    """
    path = sweep_dir / EVENTS
    if not conf.warm_start or not path.is_file():
        return None
    header = Journal(path).header()  # None when torn: the journal's own reader says so later
    if header is None or header.sweep.get("warm_start_sources") != list(conf.warm_start):
        return None
    return list(header.sweep.get("warm_start", []))


def run_sweep(
    algorithm: str,
    raw_conf: DictConfig,
    arguments: list[str],
    sweep_dir: Path,
    make_launcher: Callable[[], Any],
    compose: Callable[[list[str]], DictConfig],
    task_config: DictConfig | None = None,
    params_without: Callable[[str], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Validate everything, write the schedule, then run (or resume) the sweep.

    `compose(overrides)` is the task config of those overrides (the `hydra` node removed).

    Raises:
        SearchSpaceError, FidelityError, ValueError: before any job starts.
        ResumeMismatch: a resume of a different sweep, before anything is written.
        RuntimeError: when the failure rate is exceeded (after cancelling work in flight).
    """
    conf = typed_conf(algorithm, raw_conf)
    journaled = _journaled_warm_start(sweep_dir, conf) if conf.resume else None
    sweep = plan(algorithm, conf, arguments, task_config, params_without, journaled)
    total = sweep.record.get("total_env_steps")
    log.info(
        "%s sweep: budgets %s, brackets %s, %s full-budget equivalents, %s env steps with %d "
        "seed(s); files in %s",
        algorithm,
        sweep.record["budgets"],
        conf.limits.brackets,
        sweep.record.get("total_full_budget_equivalents", "?"),
        f"{total:,}" if total is not None else "?",
        len(conf.seeds.values),
        sweep_dir,
    )
    check_pack_function(conf.pack.function)
    validate_task(sweep, compose)

    def write_final_config(overrides: list[str]) -> None:
        """The composed task config of the fixed overrides plus the incumbent's."""
        final = OmegaConf.to_yaml(compose([*sweep.fixed, *overrides]))
        write_atomic(sweep_dir / "final_config.yaml", final)

    def write_plan() -> None:
        if task_config is not None:
            write_atomic(sweep_dir / "multirun.yaml", OmegaConf.to_yaml(task_config))
        write_atomic(sweep_dir / "fidelity_schedule.yaml", sweep.text)
        # the space in ConfigSpace's own serialisation: what readers (an Optuna export) map
        # to their distributions without parsing Hydra's sweep grammar again
        space = to_configspace(sweep.params, seed=sweep.conf.seed).to_serialized_dict()
        write_atomic(sweep_dir / SPACE_FILE, json.dumps(space, indent=1) + "\n")

    if conf.dry_run:
        if (sweep_dir / EVENTS).exists():  # a sweep lives here: its plan files stay its own
            log.info(
                "dry run into %s, which holds a sweep (%s): nothing written there; the "
                "schedule it would have:\n%s",
                sweep_dir,
                EVENTS,
                sweep.text,
            )
        else:
            write_plan()
        log.info(
            "search space, %d parameter(s):%s",
            len(sweep.params),
            "".join(f"\n  {name}: {space}" for name, space in sorted(sweep.params.items())),
        )
        if conf.random_weights:
            log.info(
                "drawn per configuration:%s",
                "".join(f"\n  {k}: uniform{tuple(v)}" for k, v in conf.random_weights.items()),
            )
        if "pack" in sweep.record:
            packs = sweep.record["pack"]
            log.info(
                "packed: up to %d trials a job, equal in %s; jobs per rung at least %s; "
                "programs per budget at most %s",
                packs["size"],
                packs["static"] or "nothing (every trial of a budget may share a job)",
                packs["min_jobs_per_rung"],
                packs["max_programs_per_budget"] or "one per trial",
            )
        log.info(
            "dry run: nothing launched; the schedule is in %s/fidelity_schedule.yaml", sweep_dir
        )
        return sweep.record
    # the composed task config belongs to the fingerprint: an edited config file changes no
    # command line (`resolve=False`: interpolations as written, nothing evaluated)
    composed = OmegaConf.to_container(compose(list(sweep.fixed)), resolve=False)
    header = {**sweep.header, "task_config": composed}
    with sweep_lock(sweep_dir) as lock:
        return _run_locked(
            sweep, sweep_dir, make_launcher, write_final_config, write_plan, header, lock
        )


def _holds_results(sweep_dir: Path) -> bool:
    """Trials recorded, or job folders (numbered, as the sweep names them), in `sweep_dir`."""
    trials = sweep_dir / TRIALS
    if trials.is_file() and trials.stat().st_size:
        return True
    return sweep_dir.is_dir() and any(p.is_dir() and p.name.isdigit() for p in sweep_dir.iterdir())


def _backend(sweep: SweepPlan, launcher: Any, sweep_dir: Path) -> tuple[Backend, int]:
    """The backend for the launcher and the mode, and how many jobs it may hold at once."""
    conf = sweep.conf
    workers = conf.workers
    if conf.warm_workers:
        return _warm_backend(sweep, launcher, sweep_dir), workers
    if conf.mode == "async" and not is_submitit_launcher(launcher):
        raise ValueError(
            "`hydra.sweeper.mode=async` needs hydra/launcher=submitit_local or submitit_slurm "
            f"(got {type(launcher).__name__}); use mode=batch for other launchers"
        )
    if conf.mode != "batch" and is_submitit_launcher(launcher):
        backend = SubmititBackend(launcher, conf.seeds.n_values, sweep.fixed, conf.pack.function)
        return backend, workers
    batch = LauncherBackend(launcher, conf.seeds.n_values, conf.pack.function)
    return batch, conf.max_batch_size or workers


def _warm_backend(sweep: SweepPlan, launcher: Any, sweep_dir: Path) -> Backend:
    """`hydra.sweeper.warm_workers=true`: local long-lived processes (`_pool`), checked."""
    from hydra._internal.core_plugins.basic_launcher import BasicLauncher

    conf = sweep.conf
    local = is_submitit_launcher(launcher) and launcher._EXECUTOR == "local"
    basic = isinstance(launcher, BasicLauncher)
    if conf.mode == "batch" or not (local or basic):
        raise ValueError(
            "`hydra.sweeper.warm_workers=true` runs the jobs in the driver's own local "
            f"processes, asynchronously; it needs hydra/launcher=local (or basic) and mode auto "
            f"or async (got {type(launcher).__name__}, mode {conf.mode}); set "
            "hydra.sweeper.warm_workers=false for this launcher"
        )
    minutes = launcher.params.get("timeout_min") if local else None
    return WarmBackend(
        launcher,
        conf.seeds.n_values,
        conf.workers,
        sweep_dir / WARM_FOLDER,
        timeout_s=None if minutes is None else 60.0 * minutes,
        fixed=sweep.fixed,
        pack_function=conf.pack.function,
    )


def _run_locked(
    sweep: SweepPlan,
    sweep_dir: Path,
    make_launcher: Callable[[], Any],
    write_final_config: Callable[[list[str]], None],
    write_plan: Callable[[], None],
    header: dict[str, Any],
    lock: HeldLock,
) -> dict[str, Any]:
    """The sweep itself, run by the one driver that holds the sweep dir's lock."""
    conf = sweep.conf
    events = sweep_dir / EVENTS
    if events.exists() and events.stat().st_size and not conf.resume:
        raise FileExistsError(
            f"{sweep_dir} already holds a sweep; pass hydra.sweeper.resume=true to continue "
            "it, or choose another hydra.sweep.dir"
        )
    logged = Journal(events).read(repair=True) if conf.resume else []
    if not logged and _holds_results(sweep_dir):
        raise FileExistsError(
            f"{sweep_dir} holds trials or job folders but {EVENTS} is "
            f"{'empty' if events.exists() else 'missing'}: the journal of that sweep is lost, "
            "so it can be neither resumed nor safely overwritten; choose another "
            "hydra.sweep.dir (or restore the journal from a copy)"
        )
    if conf.resume and not logged:
        raise FileNotFoundError(
            f"hydra.sweeper.resume=true, but {sweep_dir} holds no sweep (no {EVENTS}, or an "
            "empty one): name the sweep to continue with hydra.sweep.dir=<its folder> (the "
            "default folder has a timestamp, so a new command gets a new one)"
        )
    backend, capacity = _backend(sweep, make_launcher(), sweep_dir)
    loop = SweepLoop(
        sweep.new_optimizer(),
        backend,
        conf,
        sweep_dir,
        write_final_config,
        fixed_overrides=sweep.fixed,
        header=header,
        max_trials=sweep.n_trials,
        total_env_steps=sweep.total_env_steps,
        capacity=capacity,
        lock=lock,
    )
    if logged:
        loop.replay(logged)  # refuses another sweep's journal before anything is written
    write_plan()
    try:
        with _signals_stop(loop):
            loop.run()
    except (DriverStopped, StopNow):
        log.error("to continue this sweep: %s", resume_command(sweep_dir))
        raise
    finally:
        backend.close()
    best = loop.state.best()
    if best is None:
        log.info("sweep finished without a result under its incumbent rule; files in %s", sweep_dir)
    else:
        log.info(
            "sweep finished: %d trials; incumbent %.6g (%s) at %d steps: %s; files in %s",
            len(loop.state.trials),
            conf.sign * best.fitness,
            conf.direction,
            best.trial.budget,
            " ".join(f"{k}={v}" for k, v in sorted(best.trial.config.items())),
            sweep_dir,
        )
    return {
        "best_value": None if best is None else conf.sign * best.fitness,
        "best_params": None if best is None else best.trial.config,
        "n_trials": len(loop.state.trials),
    }
