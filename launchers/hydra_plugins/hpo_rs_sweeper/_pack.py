"""A packed job: the runs of several trials in one process, trained by the task's pack function.

Each member is composed and set up by Hydra exactly as its own job would be (`run_job`: its
job number, folder, `.hydra/` files and log), with a task function that only keeps the
config; the task's `hydra.sweeper.pack.function` then trains them all at once (in one
compiled program where it can) and returns one task return per member, or the exception
that failed that member alone. A member's return is read as any job's (`outcome_from_return`).
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
from collections.abc import Callable, Sequence
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, run_job, setup_globals
from omegaconf import DictConfig, open_dict

Launch = tuple[list[str], int]  # a member's overrides and its job number
PackFunction = Callable[[list[tuple[DictConfig, DictConfig]]], Sequence[Any]]


def member_id(pack: str, index: int) -> str:
    """The job id of a packed job's `index`-th member (what the journal's submit names)."""
    return f"{pack}+{index}"


def pack_of(job_id: str) -> tuple[str, int | None]:
    """The scheduler's job of `job_id` and the member's index in it (`member_id` read back).

    A job id of its own (not a member's) is its own job, with no index.
    """
    pack, plus, index = job_id.rpartition("+")
    return (pack, int(index)) if plus else (job_id, None)


def load_function(name: str) -> PackFunction:
    """The task's pack function from its 'module:function'."""
    module, _, attribute = name.partition(":")
    function: PackFunction = getattr(importlib.import_module(module), attribute)
    return function


def member_config(launcher: Any, overrides: Sequence[str], job_num: int) -> DictConfig:
    """A job's config as the submitit launcher composes it in its job: its id and number set."""
    config: DictConfig = launcher.hydra_context.config_loader.load_sweep_config(
        launcher.config, list(overrides)
    )
    with open_dict(config):
        config.hydra.job.id, config.hydra.job.num = _job_id(job_num), job_num
    return config


class OneJob:
    """One job, run as the submitit launcher's own job callable runs it, in any process.

    (That callable reads its job id from submitit's environment, which a warm worker lacks.)
    """

    def __init__(self, launcher: Any) -> None:
        self.launcher = launcher

    def __call__(
        self,
        overrides: Sequence[str],
        job_num: int,
        singleton_state: dict[type, Singleton] | None = None,
    ) -> JobReturn:
        """Hydra's `run_job` of the task on the job's config."""
        if singleton_state is not None:
            Singleton.set_state(singleton_state)
        setup_globals()
        return run_job(
            hydra_context=self.launcher.hydra_context,
            task_function=self.launcher.task_function,
            config=member_config(self.launcher, overrides, job_num),
            job_dir_key="hydra.sweep.dir",
            job_subdir_key="hydra.sweep.subdir",
        )


class PackJob:
    """What runs a packed job: in a submitit job, a warm worker, or in-process (batch).

    Holds the launcher (set up by Hydra: its config, context and task function), as the
    submitit launcher's own job callable does.
    """

    def __init__(self, launcher: Any, function: str) -> None:
        self.launcher, self.function = launcher, function

    def __call__(
        self, members: Sequence[Launch], singleton_state: dict[type, Singleton] | None = None
    ) -> list[JobReturn]:
        """Set up every member as its own Hydra job, then train them with the pack function.

        Returns one `JobReturn` per member, in order: failed alone where the pack function
        returned an exception for it, all failed where the function itself raised.
        """
        if singleton_state is not None:  # another process: Hydra's state as sent
            Singleton.set_state(singleton_state)
        setup_globals()
        kept: list[tuple[DictConfig, DictConfig]] = []

        def keep(task_config: DictConfig) -> None:
            hydra_config: Any = HydraConfig.get()  # a DictConfig of HydraConf's schema
            kept.append((task_config, copy.deepcopy(hydra_config)))

        returns = []
        for overrides, job_num in members:
            returns.append(
                run_job(
                    hydra_context=self.launcher.hydra_context,
                    task_function=keep,
                    config=member_config(self.launcher, overrides, job_num),
                    job_dir_key="hydra.sweep.dir",
                    job_subdir_key="hydra.sweep.subdir",
                )
            )
        try:
            values = list(load_function(self.function)(kept))
            if len(values) != len(members):
                raise ValueError(
                    f"the pack function {self.function} returned {len(values)} values for "
                    f"{len(members)} members"
                )
        except Exception as err:  # noqa: BLE001 - as run_job: the job's failure, for each member
            values = [err] * len(members)
        return [
            dataclasses.replace(ret, status=_status(value), _return_value=value)
            for ret, value in zip(returns, values, strict=True)
        ]


def _status(value: Any) -> JobStatus:
    """A member's status: failed where its value is the exception that failed it."""
    return JobStatus.FAILED if isinstance(value, BaseException) else JobStatus.COMPLETED


def _job_id(job_num: int) -> str:
    """The member's `hydra.job.id`: its scheduler's job id where there is one."""
    try:
        import submitit

        return f"{submitit.JobEnvironment().job_id}_{job_num}"
    except RuntimeError:  # not in a submitit job (a batch launcher, in-process)
        return f"job_id_for_{job_num}"
