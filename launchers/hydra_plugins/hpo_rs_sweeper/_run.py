"""Build a sweep from its config: validate, plan (fidelity schedule), then run or resume."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import shlex
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra_plugins.hpo_rs_sweeper._backends import (
    LauncherBackend,
    SubmititBackend,
    is_submitit_launcher,
)
from hydra_plugins.hpo_rs_sweeper._fidelity import Schedule, make_schedule
from hydra_plugins.hpo_rs_sweeper._impl import (
    EVENTS,
    DriverStopped,
    Journal,
    Settings,
    SweepLoop,
    settings_from,
    sweep_lock,
    write_atomic,
)
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB, RandomSearch
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError, to_configspace
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


def resume_command(sweep_dir: Path) -> str:
    """The command line that continues this sweep (the same one, resumed, in its folder)."""
    extra = ["hydra.sweeper.resume=true", f"hydra.sweep.dir={sweep_dir}"]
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
        if loop.stop_requested:
            raise KeyboardInterrupt(f"second {name}")
        loop.stop_requested = name
        log.warning("%s: stopping after the current step (send it again to stop at once)", name)

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def split_arguments(arguments: list[str]) -> tuple[list[str], dict[str, str]]:
    """Command-line overrides: fixed ones (passed to every job) and sweeps (added to the space)."""
    parser = OverridesParser.create()
    fixed, sweeps = [], {}
    for override in parser.parse_overrides(arguments):
        if override.is_sweep_override():
            # the value as typed (Hydra cannot print a sweep back); the space parses it again
            line = override.input_line or ""
            sweeps[override.key_or_group] = line.split("=", 1)[1]
        else:
            fixed.append(override.input_line or "")
    return fixed, sweeps


def check_paths(config: DictConfig, names: list[str]) -> None:
    """Every searched parameter must exist in the composed config (`+key` adds a new one)."""
    missing = object()
    for name in names:
        if name.startswith("+"):
            continue
        if OmegaConf.select(config, name, default=missing, throw_on_missing=False) is missing:
            raise SearchSpaceError(
                f"`{name}`: no such key in the composed config; check the parameter path"
            )


def schedule_record(
    schedule: Schedule, algorithm: str, n_brackets: int | None, n_trials: int | None, n_seeds: int
) -> dict[str, Any]:
    """What `fidelity_schedule.yaml` records, with the total cost of the limits given."""
    record: dict[str, Any] = {
        "algorithm": algorithm,
        "eta": schedule.eta,
        "rungs": [
            f"max/{schedule.eta ** (schedule.s_max - r)}" if r < schedule.s_max else "max"
            for r in range(schedule.s_max + 1)
        ],
        "budgets": list(schedule.budgets),
        "bracket_sizes": {
            f"s={s}": list(schedule.bracket_sizes(s)) for s in range(schedule.s_max, -1, -1)
        },
        "n_seeds": n_seeds,
    }
    if algorithm == "dehb" and n_brackets is not None:
        steps = sum(schedule.bracket_steps(schedule.bracket_s(i)) for i in range(n_brackets))
        record.update(
            n_brackets=n_brackets,
            total_full_budget_equivalents=schedule.total_full_budget_equivalents(n_brackets),
            total_env_steps=steps * n_seeds,
        )
    elif algorithm == "random" and n_trials is not None:
        record.update(
            n_trials=n_trials,
            total_full_budget_equivalents=float(n_trials),
            total_env_steps=n_trials * schedule.budgets[-1] * n_seeds,
        )
    return record


def make_optimizer(
    algorithm: str, conf: DictConfig, space: Any, schedule: Schedule
) -> tuple[DEHB | RandomSearch, int | None]:
    """The optimizer of `algorithm` and its trial limit.

    Random search without a trial limit gets as many full-budget trials as the bracket
    limit would cost DEHB.
    """
    n_brackets = conf.limits.brackets
    n_trials = conf.limits.n_trials
    if algorithm == "dehb":
        if conf.de.strategy != "rand1_bin":  # the protocol's; the only one implemented
            raise ValueError(
                f"`hydra.sweeper.de.strategy` is {conf.de.strategy!r}; allowed: rand1_bin"
            )
        dehb = DEHB(
            space,
            schedule,
            int(conf.seed),
            mutation_factor=float(conf.de.mutation_factor),
            crossover_prob=float(conf.de.crossover_prob),
            max_brackets=n_brackets,
        )
        return dehb, n_trials
    if n_trials is None and n_brackets is not None:
        n_trials = round(schedule.total_full_budget_equivalents(int(n_brackets)))
    return RandomSearch(space, schedule, int(conf.seed), max_trials=n_trials), n_trials


def run_sweep(
    algorithm: str,
    conf: DictConfig,
    arguments: list[str],
    sweep_dir: Path,
    make_launcher: Callable[[], Any],
    write_final_config: Callable[[list[str]], None],
    task_config: DictConfig | None = None,
    params_without: Callable[[str], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Validate everything, write the schedule, then run (or resume) the sweep.

    Raises:
        SearchSpaceError, FidelityError, ValueError: before any job starts.
        RuntimeError: when the failure rate is exceeded (after cancelling work in flight).
    """
    fixed, cli_sweeps = split_arguments(arguments)
    params = {**OmegaConf.to_container(conf.params, resolve=True), **cli_sweeps}  # type: ignore[dict-item]
    for override in fixed:
        key = override.split("=", 1)[0].lstrip("+~")
        # a fixed value the space derives from (the baseline of a relative choice) matters;
        # one the space ignores would be overridden in every job without a word
        if key in params and (params_without is None or params_without(override) == params):
            raise SearchSpaceError(
                f"`{key}` is in the search space, so its fixed value {override!r} would be "
                f"ignored: drop the override, or take `{key}` out of hydra.sweeper.params"
            )
    space = to_configspace(params, seed=int(conf.seed))
    if task_config is not None:
        check_paths(task_config, [*params, *conf.random_weights])
    overlap = sorted(set(params) & set(conf.random_weights))
    if overlap:
        raise SearchSpaceError(
            f"{overlap}: a parameter cannot be both searched and drawn at random"
        )
    settings = settings_from(conf)
    schedule = make_schedule(
        int(conf.fidelity.max),
        conf.fidelity.min,
        int(conf.fidelity.eta),
        int(conf.fidelity.quantum),
    )
    n_brackets = conf.limits.brackets
    optimizer, n_trials = make_optimizer(algorithm, conf, space, schedule)
    if (
        n_brackets is None
        and n_trials is None
        and settings.max_env_steps is None
        and settings.max_wall_s is None
    ):
        raise ValueError(
            "an endless sweep: set one of hydra.sweeper.limits.brackets, n_trials, env_steps "
            "or wall_time_s"
        )

    one_trial = schedule.budgets[0] * len(settings.seeds)
    if settings.max_env_steps is not None and settings.max_env_steps < one_trial:
        raise ValueError(
            f"`hydra.sweeper.limits.env_steps` ({settings.max_env_steps}) is less than one trial "
            f"at the lowest budget ({schedule.budgets[0]} x {len(settings.seeds)} seeds = "
            f"{one_trial}): the sweep would run nothing"
        )
    plan = schedule_record(schedule, algorithm, n_brackets, n_trials, len(settings.seeds))
    settings = dataclasses.replace(settings, planned_env_steps=plan.get("total_env_steps"))
    plan_text = OmegaConf.to_yaml(OmegaConf.create(plan))
    total = plan.get("total_env_steps")
    log.info(
        "%s sweep: budgets %s, brackets %s, %s full-budget equivalents, "
        "%s env steps with %d seed(s); "
        "files in %s",
        algorithm,
        plan["budgets"],
        n_brackets,
        plan.get("total_full_budget_equivalents", "?"),
        f"{total:,}" if total is not None else "?",
        len(settings.seeds),
        sweep_dir,
    )
    if conf.dry_run:
        write_atomic(sweep_dir / "fidelity_schedule.yaml", plan_text)
        log.info(
            "dry run: nothing launched; the schedule is in %s", sweep_dir / "fidelity_schedule.yaml"
        )
        return plan

    header = {
        "algorithm": algorithm,
        "fixed_overrides": fixed,
        "space": params,
        "random_weights": OmegaConf.to_container(conf.random_weights, resolve=True),
        "seeds": list(settings.seeds),
        "seed_key": settings.seed_key,
        "seed_mode": settings.seed_mode,
        "direction": settings.direction,
        "fidelity_key": settings.fidelity_key,
        "budgets": list(schedule.budgets),
        "sweep_seed": settings.sweep_seed,
        "de": OmegaConf.to_container(conf.de, resolve=True) if "de" in conf else None,
    }
    with sweep_lock(sweep_dir):
        return _run_locked(
            conf,
            fixed,
            settings,
            optimizer,
            schedule,
            sweep_dir,
            make_launcher,
            write_final_config,
            header,
            plan_text,
        )


def _run_locked(
    conf: DictConfig,
    fixed: list[str],
    settings: Settings,
    optimizer: DEHB | RandomSearch,
    schedule: Schedule,
    sweep_dir: Path,
    make_launcher: Callable[[], Any],
    write_final_config: Callable[[list[str]], None],
    header: dict[str, Any],
    plan_text: str,
) -> dict[str, Any]:
    """The sweep itself, run by the one driver that holds the sweep dir's lock."""
    events = sweep_dir / EVENTS
    if events.exists() and not conf.resume:
        raise FileExistsError(
            f"{sweep_dir} already holds a sweep; pass hydra.sweeper.resume=true to continue "
            "it, or choose another hydra.sweep.dir"
        )
    if conf.resume and not events.exists():
        raise FileNotFoundError(
            f"hydra.sweeper.resume=true, but {sweep_dir} holds no sweep (no {EVENTS}): name the "
            "sweep to continue with hydra.sweep.dir=<its folder> (the default folder has a "
            "timestamp, so a new command gets a new one)"
        )
    launcher = make_launcher()
    n_values = len(settings.seeds) if settings.seed_mode == "all" else 1
    mode = str(conf.mode)
    if mode not in ("auto", "async", "batch"):
        raise ValueError(f"`hydra.sweeper.mode` is {mode!r}; allowed: auto, async, batch")
    if mode == "async" and not is_submitit_launcher(launcher):
        raise ValueError(
            "`hydra.sweeper.mode=async` needs hydra/launcher=submitit_local or submitit_slurm "
            f"(got {type(launcher).__name__}); use mode=batch for other launchers"
        )
    backend = (
        SubmititBackend(launcher, n_values, fixed)
        if mode != "batch" and is_submitit_launcher(launcher)
        else LauncherBackend(launcher, n_values)
    )
    loop = SweepLoop(
        optimizer,
        backend,
        settings,
        sweep_dir,
        schedule,
        lambda overrides: write_final_config([*fixed, *overrides]),
        fixed_overrides=fixed,
        header=header,
    )
    if conf.resume and Journal(events).read():
        loop.replay()  # refuses another sweep's journal before anything is written
    write_atomic(sweep_dir / "fidelity_schedule.yaml", plan_text)
    try:
        with _signals_stop(loop):
            loop.run()
    except DriverStopped:
        log.error("to continue this sweep: %s", resume_command(sweep_dir))
        raise
    best = loop.best()
    if best is None:
        log.info("sweep finished without a result under its incumbent rule; files in %s", sweep_dir)
    else:
        log.info(
            "sweep finished: %d trials; incumbent %.6g (%s) at %d steps: %s; files in %s",
            len(loop.finished),
            settings.sign * best[1],
            settings.direction,
            best[0].budget,
            " ".join(f"{k}={v}" for k, v in sorted(best[0].config.items())),
            sweep_dir,
        )
    return {
        "best_value": None if best is None else settings.sign * best[1],
        "best_params": None if best is None else best[0].config,
        "n_trials": len(loop.finished),
    }
