"""Experiment tracking, off by default: `logger=tensorboard` or `logger=wandb`, in the job dir.

One small protocol, `Tracker.scalars(step, values)`, that every trainer feeds: the periodic
evaluations (o_goal, default-shaped return, the objective), and what the libraries report
while training (SB3's `train/*` losses and `rollout/*` episode returns through its own logger,
bridged in the SBX trainer; Brax's `training/*` metrics through `progress_fn`). Steps are env
steps. At the end, `Tracker.summary` records what a sweep reads: the value told to the
sweeper (`final/told_value`, as the run's last scalar), the final o_goal and default-shaped
return, and the trial's hyperparameters and reward weights (TensorBoard's HParams view, W&B's
summary and config). Training returns are of the shaped reward and say so
(`rollout/ep_rew_mean_shaped`); `eval/default_return_mean` is the default-shaped one.
TensorBoard writing uses tensorboardX (a Brax dependency); W&B its own client (the `wandb`
extra), offline unless `logger.mode` says otherwise, so a cluster node needs no network
(`wandb sync` uploads later). No torch here: Brax jobs and the sweep driver import this.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, Protocol, cast

from hpo_rs.algos.base import ScalarSink
from hpo_rs.typed import ConfigError

TRACKERS = ("none", "tensorboard", "wandb")


class Tracker(ScalarSink, Protocol):
    """Where a training's scalars go (finite numbers only), and when they are flushed."""

    def summary(self, step: int, final: Mapping[str, float], hparams: Mapping[str, Any]) -> None:
        """The run's outcome (`final`, as `final/<name>` scalars at `step`) and its trial."""
        ...

    def close(self) -> None:
        """Flush and release."""
        ...


class NoTracker:
    """Tracking off: nothing is recorded."""

    def scalars(self, step: int, values: Mapping[str, Any]) -> None:
        """Nothing."""

    def summary(self, step: int, final: Mapping[str, float], hparams: Mapping[str, Any]) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""


class TensorBoardTracker:
    """TensorBoard event files under `folder` (tensorboardX's writer)."""

    def __init__(self, folder: Path) -> None:
        from tensorboardX import SummaryWriter  # type: ignore[import-untyped]

        self.folder = folder
        self._writer = SummaryWriter(logdir=str(folder))

    def scalars(self, step: int, values: Mapping[str, Any]) -> None:
        """One scalar per finite numeric value (JAX and NumPy scalars included)."""
        for key, value in values.items():
            number = _number(value)
            if number is not None:
                self._writer.add_scalar(key, number, global_step=int(step))

    def summary(self, step: int, final: Mapping[str, float], hparams: Mapping[str, Any]) -> None:
        """`final/*` scalars, and an HParams session of the trial with the same metrics."""
        metrics = {f"final/{k}": n for k, v in final.items() if (n := _number(v)) is not None}
        self.scalars(step, metrics)
        self._writer.add_hparams(
            {k: _hparam(v) for k, v in hparams.items()}, metrics, name="hparams"
        )

    def close(self) -> None:
        """Flush the event file."""
        self._writer.close()


class WandbTracker:
    """One W&B run per training, its files under `folder`, plotted against `env_steps`.

    W&B's own step must only grow, but SB3's logger and the periodic evaluations report in
    their own order; a custom step metric (`define_metric`) takes any order. The run's config
    is the training's resolved config; runs of one sweep share a group (the sweep folder).
    """

    def __init__(
        self, folder: Path, settings: Mapping[str, Any], name: str, run_config: Mapping[str, Any]
    ) -> None:
        import wandb  # the optional extra; `check_tracker` said whether it is there

        folder.mkdir(parents=True, exist_ok=True)
        self._run = wandb.init(
            dir=str(folder),
            project=str(settings.get("project") or "hpo-rs"),
            entity=settings.get("entity"),
            group=settings.get("group"),
            name=name,
            mode=cast(Literal["offline", "online", "disabled"], settings.get("mode", "offline")),
            config=dict(run_config),
            settings=wandb.Settings(console="off", quiet=True, x_disable_stats=True),
        )
        self._run.define_metric("env_steps")
        self._run.define_metric("*", step_metric="env_steps")

    def scalars(self, step: int, values: Mapping[str, Any]) -> None:
        """The finite numeric values, with the env step they belong to."""
        numbers = {k: n for k, v in values.items() if (n := _number(v)) is not None}
        if numbers:
            self._run.log({**numbers, "env_steps": int(step)})

    def summary(self, step: int, final: Mapping[str, float], hparams: Mapping[str, Any]) -> None:
        """`final/*` in the history and the run's summary; the trial under config `trial`."""
        metrics = {f"final/{k}": n for k, v in final.items() if (n := _number(v)) is not None}
        self.scalars(step, metrics)
        for key, value in metrics.items():
            self._run.summary[key] = value
        self._run.config["trial"] = dict(hparams)

    def close(self) -> None:
        """Finish the run (writes its files; uploads unless offline)."""
        self._run.finish()


WANDB_MODES = ("offline", "online", "disabled")


def _hparam(value: Any) -> bool | int | float | str:
    """A value TensorBoard's HParams accepts (numbers, strings, booleans; others as text)."""
    if isinstance(value, bool | int | float | str):
        return value
    number = _number(value)
    return number if number is not None else str(value)


def _number(value: Any) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def check_tracker(settings: Mapping[str, Any]) -> None:
    """Refuse a `logger` group that cannot track, before anything is trained.

    Raises:
        ConfigError: for an unknown `logger.name` or W&B mode (listing the allowed ones), or
            `logger=wandb` without the wandb package.
    """
    name = settings.get("name", "none")
    if name not in TRACKERS:
        raise ConfigError(f"`logger.name` is {name!r}; allowed: {', '.join(TRACKERS)}")
    if name != "wandb":
        return
    if settings.get("mode", "offline") not in WANDB_MODES:
        raise ConfigError(
            f"`logger.mode` is {settings['mode']!r}; allowed: {', '.join(WANDB_MODES)}"
        )
    if importlib.util.find_spec("wandb") is None:
        raise ConfigError(
            "`logger=wandb` needs the wandb extra: pip install 'hpo-rs[wandb]' "
            "(make install includes it)"
        )


def make_tracker(
    settings: Mapping[str, Any], output_dir: Path, run_config: Mapping[str, Any]
) -> Tracker:
    """The tracker the `logger` group asks for (checked by `check_tracker`), in the job dir."""
    check_tracker(settings)
    name = settings.get("name", "none")
    if name == "tensorboard":
        return TensorBoardTracker(output_dir / "tensorboard")
    if name == "wandb":
        group = settings.get("group") or output_dir.parent.name
        return WandbTracker(output_dir, {**settings, "group": group}, output_dir.name, run_config)
    return NoTracker()
