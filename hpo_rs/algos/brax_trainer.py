"""One Brax adapter for PPO and SAC: `brax.training.agents.{ppo,sac}.train`, upstream, unmodified.

Both run their own training loop in JAX; we only pass constructor arguments and callbacks.
Periodic evaluation is ours (all episodes in parallel in one jitted rollout of the canonical
env, per-episode o_goal and default-shaped return), run on the parameters upstream hands out:
PPO through `policy_params_fn`; SAC, which has no such callback, through the checkpoint it
writes before every `progress_fn` call. Brax's own evaluator is switched off (PPO) or reduced
to one env (SAC, where it cannot be switched off).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from brax.training.agents.ppo import networks as ppo_networks
from brax.training.agents.ppo import train as ppo
from brax.training.agents.sac import checkpoint as sac_checkpoint
from brax.training.agents.sac import networks as sac_networks
from brax.training.agents.sac import train as sac

from hpo_rs.algos.base import (
    Checkpoints,
    ScalarSink,
    TrainResult,
    evaluation_count,
    evaluation_epochs,
    whole_units,
)
from hpo_rs.algos.brax_policy import network_config, save_checkpoint
from hpo_rs.algos.brax_rollout import BraxRollouts
from hpo_rs.envs import make_env
from hpo_rs.objectives import Objective
from hpo_rs.spec import AlgoSpec, RunSpec

logging.getLogger("absl").setLevel(logging.WARNING)  # Brax logs every update's metrics at INFO

BRAX_NAMES: dict[str, dict[str, str]] = {
    "ppo": {
        "learning_rate": "learning_rate",
        "gae_lambda": "gae_lambda",
        "clip_range": "clipping_epsilon",
        "ent_coef": "entropy_cost",
        "vf_coef": "vf_loss_coefficient",
        "batch_size": "batch_size",
        "n_minibatches": "num_minibatches",
        "n_steps": "unroll_length",
        "n_epochs": "num_updates_per_batch",
        "n_envs": "num_envs",
        "max_grad_norm": "max_grad_norm",
        "normalize_advantage": "normalize_advantage",
        "normalize_observations": "normalize_observations",
    },
    "sac": {
        "learning_rate": "learning_rate",
        "tau": "tau",
        "batch_size": "batch_size",
        "n_envs": "num_envs",
        "gradient_steps": "grad_updates_per_step",
        "learning_starts": "min_replay_size",
        "buffer_size": "max_replay_size",
        "normalize_observations": "normalize_observations",
    },
}
"""Our (SB3) hyperparameter names -> Brax's `train` arguments: the only place names are mapped."""

HARNESS_FIELDS = frozenset(
    {
        "one_minus_gamma",  # -> discounting
        "net_arch",  # -> the network factory
        "training_steps",
        "eval_every_steps",
        "vec_env",  # SBX only (validated: dummy)
        "train_freq",  # SAC: Brax steps every env once per update round (validated: 1)
        "ent_coef",  # SAC: Brax always tunes the entropy coefficient ("auto")
    }
)


def to_brax_kwargs(algo: AlgoSpec) -> dict[str, Any]:
    """Brax `train` keyword arguments of `algo` (without env, steps, seeds and callbacks)."""
    names = BRAX_NAMES[algo.name]
    values = dataclasses.asdict(algo.hyperparameters)
    kwargs = {names[k]: v for k, v in values.items() if k in names}
    kwargs["discounting"] = algo.gamma
    hidden = tuple(algo.hyperparameters.net_arch)
    if algo.name == "ppo":
        kwargs["network_factory"] = functools.partial(
            ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=hidden
        )
    else:
        kwargs["network_factory"] = functools.partial(
            sac_networks.make_sac_networks, hidden_layer_sizes=hidden
        )
    return kwargs


def brax_schedule(budget: int, algo: str, kwargs: dict[str, Any], wanted: int) -> tuple[int, int]:
    """`num_timesteps` and periodic evaluations for which Brax trains within one unit of `budget`.

    Brax trains `prefill + evals * ceil((num_timesteps - prefill) / (evals * unit)) * unit`
    env steps (`brax/training/agents/{ppo,sac}/train.py`; unit: one PPO update of
    `batch_size * unroll_length * num_minibatches` steps, one SAC collection step of every
    env; prefill: SAC's `min_replay_size` rounded up to whole env steps, PPO none), so the
    nominal budget can be overshot by up to `evals` units (1.25x at the paper's budget). Here
    the whole units that fit the budget are trained, in as many evaluation epochs as wanted
    that divide them: `budget - unit < trained <= budget` for every rung and batch size of
    the paper's schedule. A budget below one unit trains one unit, the least Brax can.
    """
    if algo == "ppo":
        prefill = 0
        unit = int(kwargs["batch_size"]) * int(kwargs["unroll_length"])
        unit *= int(kwargs["num_minibatches"])
    else:
        envs = int(kwargs["num_envs"])
        prefill, unit = -(-int(kwargs["min_replay_size"]) // envs) * envs, envs
    units = whole_units(budget - prefill, unit)
    return prefill + units * unit, evaluation_epochs(units, wanted)


class _Evaluations(BraxRollouts):
    """Brax's side of the evaluation protocol: jitted rollouts of the canonical env.

    `checkpoints` (set by the trainer) does the rest.
    """

    def __init__(self, spec: RunSpec, canonical_env: Any, tracker: ScalarSink) -> None:
        super().__init__(spec, canonical_env)
        self.tracker = tracker
        self.checkpoints: Checkpoints | None = None

    def track_training(self, step: int, metrics: Mapping[str, Any]) -> None:
        """Brax's `training/*` metrics (losses, steps per second) to the tracker.

        Its own `eval/*` are left out (SAC's cannot be switched off and runs one env).
        """
        self.tracker.scalars(step, {k: v for k, v in metrics.items() if k.startswith("training/")})

    def record(self, make_policy: Callable[..., Any], params: Any, step: int) -> None:
        """A periodic evaluation of `params` (the policy is made by `make_policy`)."""
        assert self.checkpoints is not None
        self.make_policy = make_policy
        self.checkpoints.record(step, params)


class BraxTrainer:
    """Trains Brax PPO or SAC on the shaped env; evaluates on the canonical env."""

    def train(self, spec: RunSpec, objective: Objective, tracker: ScalarSink) -> TrainResult:
        """Train `spec.budget_steps` steps, evaluating periodically; select and re-evaluate.

        Raises:
            KeyError: for an algorithm without a Brax agent here.
        """
        if spec.algo.name not in BRAX_NAMES:
            raise KeyError(
                f"Brax has no `algo.name={spec.algo.name}` here; known: {', '.join(BRAX_NAMES)}"
            )
        start = time.perf_counter()
        shaped = make_env(spec.env, reward="shaped")
        evaluations = _Evaluations(spec, make_env(spec.env, reward="canonical"), tracker)
        checkpoints = Checkpoints(spec, objective, tracker, evaluations.rollout, started=start)
        evaluations.checkpoints = checkpoints
        kwargs = to_brax_kwargs(spec.algo)
        steps, n_evals = brax_schedule(
            spec.budget_steps, spec.algo.name, kwargs, evaluation_count(spec)
        )
        common: dict[str, Any] = {
            "environment": shaped,
            "num_timesteps": steps,
            "episode_length": spec.env.episode_steps,
            "num_evals": n_evals + 1,  # Brax counts the one before training
            "seed": spec.seed,
            **kwargs,
        }
        normalize = bool(kwargs["normalize_observations"])
        config = network_config(spec.algo.name, shaped, normalize, kwargs["network_factory"])
        train = _train_ppo if spec.algo.name == "ppo" else _train_sac
        evaluations.make_policy = train(common, evaluations)
        result = checkpoints.result(checkpoints.points[-1].env_steps)
        save = functools.partial(save_checkpoint, spec.algo.name, result.selected_params, config)
        return dataclasses.replace(result, save_policy=save)


def _train_ppo(common: dict[str, Any], evaluations: _Evaluations) -> Callable[..., Any]:
    def on_params(step: int, make_policy: Callable[..., Any], params: Any) -> None:
        if step > 0:  # Brax also calls it with the initial parameters
            evaluations.record(make_policy, params, step)

    make_policy, _, _ = ppo.train(
        **common,
        run_evals=False,
        policy_params_fn=on_params,
        progress_fn=evaluations.track_training,
        deterministic_eval=True,
    )
    return make_policy  # type: ignore[no-any-return]


def _train_sac(common: dict[str, Any], evaluations: _Evaluations) -> Callable[..., Any]:
    # Brax SAC hands out no parameters during training, but it checkpoints them right before
    # each `progress_fn` call; our network factory keeps the network it builds, so the
    # policy is made exactly as upstream makes it.
    built: list[Any] = []
    factory = common.pop("network_factory")

    def network_factory(*args: Any, **kwargs: Any) -> Any:
        built.append(factory(*args, **kwargs))
        return built[-1]

    with tempfile.TemporaryDirectory(prefix="brax_sac_") as folder:

        def on_progress(step: int, metrics: Any) -> None:
            evaluations.track_training(step, metrics)
            if step == 0:
                return
            make_policy = sac_networks.make_inference_fn(built[-1])
            params = sac_checkpoint.load(Path(folder) / f"{step:012d}")
            evaluations.record(make_policy, tuple(params), step)

        sac.train(
            **common,
            network_factory=network_factory,
            checkpoint_logdir=folder,
            progress_fn=on_progress,
            num_eval_envs=1,  # upstream's own evaluation cannot be switched off
            deterministic_eval=True,
        )
    return sac_networks.make_inference_fn(built[-1])  # type: ignore[no-any-return]
