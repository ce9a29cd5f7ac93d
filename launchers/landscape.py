"""The landscape table: a Hydra callback that gathers a grid multirun's records at its end.

`experiment=landscape/<hp>_<weight>` sweeps Hydra's basic sweeper over a (hyperparameter,
reward weight, seed) grid; when the multirun ends, this callback reads every job's run record
and writes the table `analysis` plots: long rows, one per training (`hyperparameter, weight,
hp_value, weight_value, seed, o_goal`; for `gamma` the configured 1 - gamma). Only analysis's
adapter for the published data reads the study's list-in-a-cell layout. It reads JSON files
only, so it imports nothing from `hpo_rs`.

A point whose trainings did not all finish keeps the seeds that did, and the callback lists
the missing ones in `<table>.missing.csv` (the job folder of each), never dropping them
silently; rerun those points and the table is rebuilt from all records.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from collections import defaultdict
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from hydra_plugins.hpo_rs_sweeper.files import write_atomic  # the sweeper's own
from omegaconf import DictConfig, OmegaConf

from launchers.campaign_plan import RECORD  # the task's record file: one name in launchers

log = logging.getLogger(__name__)


def _select(config: dict[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        node = node[part]
    return node


class LandscapeTable(Callback):
    """Writes the landscape table of a grid multirun when it ends."""

    def __init__(
        self, table: str, hyperparameter: str, weight: str, value_key: str = "o_goal_mean"
    ) -> None:
        self.table = Path(table)
        self.names = (hyperparameter, weight)
        self.value_key = value_key

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        """Gather the sweep folder's records into the table (atomically)."""
        sweep_dir = Path(config.hydra.sweep.dir)
        axes = [str(k) for k in config.hydra.sweeper.params if k != "seed"]
        if len(axes) != 2:
            raise ValueError(
                f"a landscape sweeps two keys besides `seed` (hyperparameter, weight); "
                f"hydra.sweeper.params has {axes}"
            )
        seeds = [int(s) for s in OmegaConf.select(config, "landscape.seeds", default=[])]
        rows, missing = self.gather(sweep_dir, axes[0], axes[1], seeds)
        self.table.parent.mkdir(parents=True, exist_ok=True)
        header = ("hyperparameter", "weight", "hp_value", "weight_value", "seed", "o_goal")
        write_atomic(self.table, _csv([header, *rows]))
        missing_path = self.table.with_suffix(".missing.csv")
        if missing:
            write_atomic(missing_path, _csv([("hp_value", "weight_value", "seed"), *missing]))
            log.warning(
                "landscape: %d trainings have no record (%s); their points keep the seeds "
                "that finished",
                len(missing),
                missing_path,
            )
        elif missing_path.exists():
            missing_path.unlink()
        log.info("landscape table: %s (%d points)", self.table, len(rows))

    def gather(
        self, sweep_dir: Path, hyperparameter_key: str, weight_key: str, seeds: list[int]
    ) -> tuple[list[tuple[Any, ...]], list[tuple[Any, ...]]]:
        """One row per finished training, and the (hp, weight, seed) that are missing."""
        points: dict[tuple[float, float], dict[int, float]] = defaultdict(dict)
        for path in sorted(sweep_dir.glob(f"*/{RECORD}")):
            record = json.loads(path.read_text())
            config = record["config"]
            key = (
                float(_select(config, hyperparameter_key)),
                float(_select(config, weight_key)),
            )
            if record.get("status", "ok") == "ok":
                points[key][int(config["seed"])] = float(record[self.value_key])
            else:
                points.setdefault(key, {})
        rows, missing = [], []
        for (hp, weight), by_seed in sorted(points.items()):
            missing += [(hp, weight, s) for s in seeds if s not in by_seed]
            rows += [(*self.names, hp, weight, s, by_seed[s]) for s in sorted(by_seed)]
        return rows, missing


def _csv(rows: list[tuple[Any, ...]]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer).writerows(rows)
    return buffer.getvalue()
