"""Warm starts: configurations of earlier sweeps (or a YAML list) as a new sweep's first trials.

`hydra.sweeper.warm_start` lists sources, each an earlier sweep dir (its finished trials, the
highest budget first, then the best) or a YAML file (a list of configurations, or an
`optimization_results.yaml`, whose `best_params` is one). They are checked against this
sweep's space before anything runs, encoded as the optimiser's vectors, and asked first:
DEHB's first populations, random search's first draws. The plan puts the configurations
themselves, not the paths, into the journal header, so a resume replays exactly.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from ConfigSpace import CategoricalHyperparameter, Configuration, ConfigurationSpace
from hydra_plugins.hpo_rs_sweeper._events import EVENTS, Stop
from hydra_plugins.hpo_rs_sweeper._records import TRIALS
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError
from omegaconf import OmegaConf

log = logging.getLogger(__name__)


def _stopped(journal: Path) -> bool:
    """Whether the sweep's journal ends with a stop (no driver adds trials until a resume)."""
    lines = [line for line in journal.read_bytes().splitlines() if line.strip()]
    try:
        return bool(lines) and json.loads(lines[-1]).get("type") == Stop.kind
    except json.JSONDecodeError:
        return False  # a line being written: a live driver


def _from_sweep(folder: Path) -> list[dict[str, Any]]:
    path = folder / TRIALS
    if not path.is_file():
        raise SearchSpaceError(f"warm start `{folder}`: no {TRIALS} there (not a sweep dir)")
    lines = path.read_text().splitlines()
    records = [json.loads(line) for line in lines if line.strip()]
    done = [r for r in records if r.get("status") == "ok"]
    if not done:
        raise SearchSpaceError(
            f"warm start `{folder}`: none of its {len(records)} trial(s) finished ok: "
            "nothing to start from"
        )
    if (folder / EVENTS).is_file() and not _stopped(folder / EVENTS):
        log.warning(
            "warm start `%s`: its sweep has not stopped (its journal ends without a stop: "
            "still running, or killed); taking the %d trial(s) it had finished",
            folder,
            len(done),
        )
    done.sort(key=lambda r: (-int(r["budget"]), float(r["fitness"]), int(r["trial_id"])))
    configs: list[dict[str, Any]] = []
    for record in done:  # each configuration once, at its best
        if record["config"] not in configs:
            configs.append(record["config"])
    return configs


def _from_yaml(path: Path) -> list[dict[str, Any]]:
    data = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    if isinstance(data, dict) and isinstance(data.get("best_params"), dict):
        return [data["best_params"]]
    if isinstance(data, list) and all(isinstance(c, dict) for c in data):
        return [dict(c) for c in data]
    raise SearchSpaceError(
        f"warm start `{path}`: expected a list of configurations (parameter: value) or an "
        "optimization_results.yaml"
    )


def load_configurations(
    sources: list[str], space: ConfigurationSpace, drawn: frozenset[str] = frozenset()
) -> list[dict[str, Any]]:
    """Every source's configurations, in order, each checked against `space` (duplicates once).

    `drawn`: parameters this sweep draws per configuration (`random_weights`); an earlier
    sweep's trials record them, and they are left out here (this sweep draws its own).

    Raises:
        SearchSpaceError: for a missing or empty source (a sweep without one finished trial),
            or a configuration with a parameter outside the space, a value it does not
            allow, or an active parameter missing; naming them.
    """
    found: list[dict[str, Any]] = []
    for source in sources:
        path = Path(source)
        if path.is_dir():
            configs = _from_sweep(path)
        elif path.is_file():
            configs = _from_yaml(path)
        else:
            raise SearchSpaceError(f"warm start `{source}`: no such sweep dir or YAML file")
        if not configs:
            raise SearchSpaceError(f"warm start `{source}`: it holds no configuration")
        for found_config in configs:
            config = {k: v for k, v in found_config.items() if k not in drawn}
            _check(config, space, source)
            if config not in found:
                found.append(config)
    return found


def _check(config: dict[str, Any], space: ConfigurationSpace, source: str) -> None:
    names = sorted(space)
    outside = sorted(set(config) - set(names))
    if outside:
        raise SearchSpaceError(
            f"warm start `{source}`: parameter `{outside[0]}` is not in this sweep's search "
            f"space (its parameters: {', '.join(names)})"
        )
    try:
        Configuration(space, values=config)  # ConfigSpace checks values and conditions
    except (ValueError, KeyError) as err:
        raise SearchSpaceError(
            f"warm start `{source}`: {config} does not fit this sweep's search space: {err}"
        ) from err


def to_vector(config: dict[str, Any], space: ConfigurationSpace) -> npt.NDArray[np.float64]:
    """The vector in [0, 1]^d that `_trials.vector_to_config` decodes to `config`.

    A categorical value sits in the middle of its cell, a numeric one where ConfigSpace
    puts it; an inactive parameter (absent from `config`) at 0.5, which nothing reads.
    """
    vector = []
    for hp in sorted(space.values(), key=lambda h: h.name):
        if hp.name not in config:
            vector.append(0.5)
        elif isinstance(hp, CategoricalHyperparameter):
            index = list(hp.choices).index(config[hp.name])
            vector.append((index + 0.5) / len(hp.choices))
        else:
            vector.append(float(hp.to_vector(config[hp.name])))
    return np.asarray(vector, dtype=np.float64)
