"""How a training runs, not what it trains: tracking, compilation cache, CPU cap, reuse, policy.

None of it changes a trained value; the task spec (`hpo_rs.spec`) holds what does.

`ExecutionSpec` is built once per run (`hpo_rs.run.run`; `prepare` checks it) from the config's
top-level execution keys (`EXECUTION_KEYS`), so a run reads no raw config for them.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hpo_rs.provenance import host_key
from hpo_rs.tracking import check_tracker
from hpo_rs.typed import ConfigError, coerce

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ExecutionSpec:
    """The execution settings of one run (conf/config.yaml documents each)."""

    logger: Mapping[str, Any] = field(default_factory=dict)  # hpo_rs.tracking's settings
    compilation_cache_dir: str | None = None  # None: no persistent cache
    xla_cpu_max_isa: str | None = None  # None: XLA's own choice
    reuse_records: bool = False  # return a finished record of the same config instead
    save_policy: bool = True  # write the selected policy beside the record


EXECUTION_KEYS = frozenset(f.name for f in dataclasses.fields(ExecutionSpec))


def build_execution_spec(config: Mapping[str, Any]) -> ExecutionSpec:
    """The execution settings among `config`'s top-level keys, checked (absent: defaults).

    Raises:
        ConfigError: naming the key and the allowed values.
    """
    defaults = ExecutionSpec()
    logger = config.get("logger") or {}
    if not isinstance(logger, Mapping):
        raise ConfigError(f"`logger` is {logger!r}; expected a logger group (conf/logger/)")
    check_tracker(logger)
    isa = config.get("xla_cpu_max_isa")
    check_cpu_isa(isa)
    cache = config.get("compilation_cache_dir")
    return ExecutionSpec(
        logger=dict(logger),
        compilation_cache_dir=None
        if cache is None
        else coerce(cache, str, "compilation_cache_dir"),
        xla_cpu_max_isa=isa,
        reuse_records=coerce(
            config.get("reuse_records", defaults.reuse_records), bool, "reuse_records"
        ),
        save_policy=coerce(config.get("save_policy", defaults.save_policy), bool, "save_policy"),
    )


XLA_CPU_ISAS = ("SSE4_2", "AVX", "AVX2", "AVX512", "AVX512_VNNI", "AVX512_BF16", "AMX", "AMX_FP16")


def check_cpu_isa(isa: str | None) -> None:
    """Raise ConfigError for an `xla_cpu_max_isa` XLA does not know (null: no cap)."""
    if isa is not None and isa not in XLA_CPU_ISAS:
        raise ConfigError(
            f"`xla_cpu_max_isa` is {isa!r}; allowed: {', '.join(XLA_CPU_ISAS)} or null"
        )


def cap_cpu_isa(isa: str | None) -> None:
    """Cap XLA:CPU's code generation at `isa` (before JAX starts its backend).

    With an AVX-512 target XLA records LLVM's tuning flags `+prefer-no-gather/-scatter` among
    the compile features, and its cache loader reports them as unsupported on the very machine
    that compiled them (jax-ml/jax#38445): 306 log lines in one tiny cached Ant PPO job on an
    AVX-512 Xeon. Capped at AVX2 none, and the job ran 67.6 s against 71.4 s (XLA:CPU prefers
    256-bit vectors anyway). A `--xla_cpu_max_isa` already in XLA_FLAGS is the user's and wins.

    Raises:
        ConfigError: for a value XLA does not know, listing the allowed ones.
    """
    check_cpu_isa(isa)
    if not isa:
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "--xla_cpu_max_isa" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_cpu_max_isa={isa}".strip()


JAX_PROBE_LOGGER = "jax._src.xla_bridge"
"""Logs `Unable to initialize backend 'tpu'` at INFO in every process without a TPU."""


def quiet_jax_probe() -> None:
    """JAX's backend probe logger at WARNING: a missing TPU is no news; a missing GPU is."""
    logging.getLogger(JAX_PROBE_LOGGER).setLevel(logging.WARNING)


def before_jax_starts(execution: ExecutionSpec) -> None:
    """Set what must be set before anything starts JAX's backend. Idempotent.

    The instruction-set cap (`cap_cpu_isa`), and the libraries' known noise kept out of the
    log: JAX's backend probe (`quiet_jax_probe`); XLA's C++ warnings, `TF_CPP_MIN_LOG_LEVEL=2`
    (errors only) where it is unset or JAX's own default (`import jax` sets 1, which a process
    inherits from its parent): on AMD EPYC each program loaded from the persistent cache
    printed `Assume version compatibility. PjRt-IFRT does not track XLA executable versions.`
    (44 lines in a 25-s MountainCar training). One line of ours says how to see them again.
    """
    quiet_jax_probe()
    if os.environ.get("TF_CPP_MIN_LOG_LEVEL", "1") == "1":
        os.environ["TF_CPP_MIN_LOG_LEVEL"] = "2"
        log.info("XLA's C++ warnings are off here (TF_CPP_MIN_LOG_LEVEL=2; 0 shows them)")
    cap_cpu_isa(execution.xla_cpu_max_isa)


def use_compilation_cache(directory: str | None) -> None:
    """Share JAX's persistent compilation cache between jobs on the same kind of CPU.

    Every job of a sweep compiles the same programs; measured on 2 CPU cores, the cache takes
    a tiny Ant PPO job from 65 s (no cache) to 20 s. The cache is kept per CPU kind
    (`host_key`). Uncapped (`cap_cpu_isa`), XLA logs `Loading XLA:CPU AOT result. Target
    machine feature +prefer-no-gather is not supported on the host machine ...` for every
    cached program an AVX-512 Intel CPU loads, also the one that compiled it (jax-ml/jax#38445):
    harmless there, hence the per-CPU folders; one line of ours says so where no cap is set.
    """
    if not directory:
        return
    import jax

    config: Any = jax.config  # untyped upstream
    path = Path(directory).expanduser().resolve() / host_key()
    path.mkdir(parents=True, exist_ok=True)
    config.update("jax_compilation_cache_dir", str(path))
    config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    capped = "--xla_cpu_max_isa" in os.environ.get("XLA_FLAGS", "")
    if not capped and jax.default_backend() == "cpu":
        log.info(
            "compilation cache %s: without xla_cpu_max_isa, XLA:CPU may print 'Target machine "
            "feature +prefer-no-gather is not supported on the host machine' for each cached "
            "program; harmless, the cache holds this CPU's programs only (jax-ml/jax#38445)",
            path,
        )
