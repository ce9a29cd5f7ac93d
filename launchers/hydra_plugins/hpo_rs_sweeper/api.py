"""The sweeper's public face: what code outside it may use.

The loop, its backend protocol and outcome, the optimisers, the schedule, the search space,
the typed config, the plan and the file helpers.

Everything else in the package is private (`_*.py`) and may change without notice; a test
(`tests/plugin/test_sweeps.py::test_nothing_outside_the_sweeper_imports_its_private_modules`)
keeps the project's other packages on this face. Only re-exports live here: Hydra's plugin
scan executes every public module of a plugin package again, which would make new classes
that earlier `isinstance` tests and `except` clauses do not know.
"""

from hydra_plugins.hpo_rs_sweeper._backends import Backend, Outcome, outcome_from_return
from hydra_plugins.hpo_rs_sweeper._fidelity import Schedule, make_schedule
from hydra_plugins.hpo_rs_sweeper._files import (
    DiskFullError,
    HeldLock,
    LockLostError,
    SweepLockedError,
    finite_or_none,
    naming_a_full_disk,
    sweep_lock,
    write_atomic,
)
from hydra_plugins.hpo_rs_sweeper._loop import DriverStopped, SweepAborted, SweepLoop
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._optimizers import (
    OPTIMIZERS,
    Optimizer,
    OptimizerEntry,
    optimizer_entry,
    register_optimizer,
)
from hydra_plugins.hpo_rs_sweeper._plan import SweepPlan, plan
from hydra_plugins.hpo_rs_sweeper._random_search import RandomSearch
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError, to_configspace
from hydra_plugins.hpo_rs_sweeper._trials import Best, config_key
from hydra_plugins.hpo_rs_sweeper.config import SweeperConf, typed_conf

__all__ = [
    "DEHB",
    "OPTIMIZERS",
    "Backend",
    "Best",
    "DiskFullError",
    "DriverStopped",
    "HeldLock",
    "LockLostError",
    "Optimizer",
    "OptimizerEntry",
    "Outcome",
    "RandomSearch",
    "Schedule",
    "SearchSpaceError",
    "SweepAborted",
    "SweepLockedError",
    "SweepLoop",
    "SweepPlan",
    "SweeperConf",
    "config_key",
    "finite_or_none",
    "make_schedule",
    "naming_a_full_disk",
    "optimizer_entry",
    "outcome_from_return",
    "plan",
    "register_optimizer",
    "sweep_lock",
    "to_configspace",
    "typed_conf",
    "write_atomic",
]
