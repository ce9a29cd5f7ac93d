"""rejax's PPO and SAC (pure JAX, upstream, unmodified) on a shaped gymnax env, seeds vmapped.

A training is rejax's own loop, `train_iteration` on its `init_state`, run one evaluation
epoch a call: the epoch's length in units is a traced input, so one compiled program trains
every budget (every rung of a sweep) and hands out the actor's parameters at the end of each
epoch. Our evaluation protocol (`Checkpoints`: deterministic episodes on fixed reset seeds,
selection, re-evaluation on fresh ones) then runs on those parameters in a jitted rollout of
the canonical env. Every hyperparameter that changes no shape (learning rate, gamma, GAE
lambda, clip, entropy and value coefficients, tau) is a leaf of rejax's agent and so a traced
input, like the reward weights and alpha (leaves of the env's parameters): the seeds of a
configuration train in one program (`train_seeds`), and configurations that differ only in
those share it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import rejax
from flax import serialization
from rejax import networks

from hpo_rs.algos.base import (
    Checkpoints,
    ScalarSink,
    TrainResult,
    evaluation_count,
    evaluation_epochs,
    whole_units,
)
from hpo_rs.envs import make_env
from hpo_rs.envs.gymnax_env import GymnaxTask
from hpo_rs.evaluation import EpisodeBatch
from hpo_rs.hyperparameters import PpoHyperparameters
from hpo_rs.objectives import Objective
from hpo_rs.spec import AlgoSpec, RunSpec

POLICY_FORMAT = "rejax-actor"
"""The record's `policy.format` of a rejax actor's parameters (flax's msgpack)."""

REJAX_NAMES: dict[str, dict[str, str]] = {
    "ppo": {
        "learning_rate": "learning_rate",
        "gae_lambda": "gae_lambda",
        "clip_range": "clip_eps",
        "ent_coef": "ent_coef",
        "vf_coef": "vf_coef",
        "n_envs": "num_envs",
        "n_steps": "num_steps",
        "n_epochs": "num_epochs",
        "normalize_observations": "normalize_observations",
    },
    "sac": {
        "learning_rate": "learning_rate",
        "batch_size": "batch_size",
        "n_envs": "num_envs",
        "gradient_steps": "num_epochs",
        "learning_starts": "fill_buffer",
        "buffer_size": "buffer_size",
        "normalize_observations": "normalize_observations",
    },
}
"""Our (SB3) hyperparameter names -> rejax's config fields: the only place names are mapped.
The rest are derived in `to_rejax_config`: gamma, PPO's minibatches from `batch_size`, its
gradient clip, SAC's polyak from `tau`, the network."""

ACTIVATIONS = {"ppo": "tanh", "sac": "relu"}
"""SB3's activations (rejax's own defaults differ: swish for PPO)."""

ALGORITHMS: dict[str, Any] = {"ppo": rejax.PPO, "sac": rejax.SAC}


def to_rejax_config(algo: AlgoSpec) -> dict[str, Any]:
    """The keyword arguments of rejax `create` for `algo` (without env, steps and evaluation)."""
    hp = algo.hyperparameters
    names = REJAX_NAMES[algo.name]
    values = dataclasses.asdict(hp)
    config: dict[str, Any] = {names[k]: v for k, v in values.items() if k in names}
    config["gamma"] = algo.gamma
    hidden = tuple(int(n) for n in hp.net_arch)
    agent = {"activation": ACTIVATIONS[algo.name]}
    if isinstance(hp, PpoHyperparameters):
        config["num_minibatches"] = hp.n_envs * hp.n_steps // hp.batch_size
        config["max_grad_norm"] = math.inf if hp.max_grad_norm is None else hp.max_grad_norm
        agent["hidden_layer_sizes"] = hidden  # type: ignore[assignment]
    else:
        config["polyak"] = 1.0 - hp.tau
        config["hidden_layer_sizes"] = hidden  # rejax's SAC reads it at the top level
    config["agent_kwargs"] = agent
    return config


def rejax_schedule(budget: int, unit: int, wanted: int) -> tuple[int, int]:
    """Env steps to train and evaluation epochs: whole units within the budget, equal epochs.

    Each epoch is one call of the training program, the same number of units each (see
    `evaluation_epochs`), so no epoch rounds past the budget.
    """
    units = whole_units(budget, unit)
    return units * unit, evaluation_epochs(units, wanted)


def _checkpoint(algo: Any, ts: Any, rng: Any) -> Any:
    """The evaluation callback given to rejax: the actor's parameters and observation statistics."""
    return ts.actor_ts.params, ts.obs_rms_state


def deterministic_action(module: Any, obs: Any) -> Any:
    """The deterministic action of a rejax actor: its distribution's mode, as it acts."""
    dist = module._action_dist(obs)  # rejax's policies sample from it; we take its mode
    action = dist.mode()
    if isinstance(module, networks.SquashedGaussianPolicy):
        return module.action_loc + jnp.tanh(action) * module.action_scale
    if isinstance(module, networks.GaussianPolicy):
        return jnp.clip(action, *module.action_range)
    return action


@dataclass(frozen=True)
class Schedule:
    """A training's evaluation epochs: `epochs` of `units` rejax iterations each."""

    epochs: int
    units: int
    unit_steps: int  # env steps of one iteration (a PPO rollout, a SAC step of every env)

    @property
    def steps(self) -> int:
        """Env steps trained."""
        return self.epochs * self.units * self.unit_steps


def schedule(spec: RunSpec) -> Schedule:
    """The evaluation epochs of `spec`'s training, whole units within its budget."""
    unit = spec.algo.hyperparameters.rollout_steps
    steps, epochs = rejax_schedule(spec.budget_steps, unit, evaluation_count(spec))
    return Schedule(epochs=epochs, units=steps // unit // epochs, unit_steps=unit)


def make_agent(spec: RunSpec, task: GymnaxTask) -> Any:
    """The rejax agent of `spec` on the shaped `task`.

    Its loop lengths (`total_timesteps`, `eval_freq`) are rejax's for one iteration: this
    trainer runs the iterations itself (`schedule`), so the agent, and the program that
    trains it, are the same at every budget.
    """
    unit = spec.algo.hyperparameters.rollout_steps
    agent = ALGORITHMS[spec.algo.name].create(
        env=task.env,
        env_params=task.params,
        total_timesteps=unit,
        eval_freq=unit,
        skip_initial_evaluation=True,
        **to_rejax_config(spec.algo),
    )
    return agent.replace(eval_callback=_checkpoint)


@functools.partial(jax.jit, static_argnums=(0,))
def _start(agent_class: Any, agent: Any, key: Any) -> Any:
    """The initial training state of one member (rejax's `init_state`), as its leaves.

    One member a call: one program for every pack size (a member's start is tiny).
    """
    return jax.tree.leaves(agent_class.init_state(agent, key))


def start_states(agents: Sequence[Any], seeds: Sequence[int]) -> Any:
    """The members' initial states (agent i from seed i), their leaves stacked."""
    starts = [
        _start(type(agent), agent, jax.random.PRNGKey(seed))
        for agent, seed in zip(agents, seeds, strict=True)
    ]
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *starts)


@functools.partial(jax.jit, static_argnums=(0,))
def _train_epoch(agent_class: Any, agents: Any, states: Any, units: Any) -> Any:
    """`units` of rejax's iterations of every member: their states' leaves and checkpoints.

    A state crosses calls as its leaves only: its optimizers are closures over the agent's
    traced hyperparameters, so its structure is rebuilt here from a fresh `init_state` (whose
    values the compiler drops).
    """

    def epoch(agent: Any, leaves: Any) -> Any:
        structure = jax.tree.structure(agent_class.init_state(agent, jax.random.PRNGKey(0)))
        state = jax.tree.unflatten(structure, leaves)
        state = jax.lax.fori_loop(0, units, lambda _, ts: agent.train_iteration(ts), state)
        return jax.tree.leaves(state), _checkpoint(agent, state, None)

    return jax.vmap(epoch)(agents, states)


def stack_agents(agents: Sequence[Any]) -> Any:
    """The agents as one, each leaf stacked (the members of one program).

    Raises:
        ValueError: for agents of different programs, naming the static fields that differ
            (a network width, a number of envs: what changes shapes).
    """
    first = agents[0]
    structure: Any = jax.tree_util.tree_structure(first)
    for other in agents[1:]:
        if not structure == jax.tree_util.tree_structure(other):
            differ = [
                f.name
                for f in dataclasses.fields(first)
                if not f.metadata.get("pytree_node", True)
                and getattr(first, f.name) != getattr(other, f.name)
            ]
            raise ValueError(f"trainings of different programs cannot train together: {differ}")
    return jax.tree.map(lambda *leaves: jnp.stack([jnp.asarray(x) for x in leaves]), *agents)


def reset_keys(seeds: Sequence[int]) -> Any:
    """One PRNG key per episode, from its reset seed."""
    return jnp.stack([jax.random.PRNGKey(int(s)) for s in seeds])


def make_rollout(
    agent: Any, task: GymnaxTask, keep_states: bool = False
) -> Callable[[Any, Any], Any]:
    """A jitted (checkpoint, keys) -> per-episode (own return, default return, length).

    Episode i resets from `keys[i]` and runs the deterministic policy on the canonical
    `task` without auto-reset until it ends (all episodes in parallel, at most the episode
    limit); o_goal is the own, unshaped return. `keep_states` also returns the env's states,
    (episodes, steps, ...), the first before any step (what a renderer draws). One program
    per agent structure and env: the agent, the weights and the checkpoint are its inputs.
    """
    return functools.partial(
        _episodes, agent, task.env, task.params, horizon=task.episode_steps, keep_states=keep_states
    )


@functools.partial(jax.jit, static_argnames=("env", "horizon", "keep_states"))
def _episodes(
    agent: Any, env: Any, params: Any, checkpoint: Any, keys: Any, horizon: int, keep_states: bool
) -> Any:
    actor, normalize = agent.actor, bool(agent.normalize_observations)

    def episode(key: Any) -> Any:
        actor_params, rms = checkpoint
        reset_key, run_key = jax.random.split(key)
        obs, state = env.reset(reset_key, params)

        def step(carry: Any, step_key: Any) -> Any:
            obs, state, done, own, shaped, length = carry
            seen = agent.normalize_obs(rms, obs) if normalize else obs
            action = actor.apply(actor_params, seen[None], method=deterministic_action)[0]
            obs, next_state, reward, own_reward, ends, _ = env.transition(
                step_key, state, action, params
            )
            live = jnp.logical_not(done)
            carry = (
                obs,
                next_state,
                done | ends,
                own + jnp.where(live, own_reward, 0.0),
                shaped + jnp.where(live, reward, 0.0),
                length + live,
            )
            return carry, (state.inner if keep_states else None)

        zero = jnp.float32(0.0)
        start = (obs, state, jnp.bool_(False), zero, zero, jnp.int32(0))
        final, states = jax.lax.scan(step, start, jax.random.split(run_key, horizon))
        scores = final[3], final[4], final[5]
        return (scores, states) if keep_states else scores

    return jax.vmap(episode)(keys)


def episode_batch(scores: Any) -> EpisodeBatch:
    """The rollout's (own return, default return, length) as the evaluation's batch."""
    own, shaped, length = (np.asarray(x) for x in scores)
    return EpisodeBatch(
        o_goal=own.astype(np.float64),
        default_return=shaped.astype(np.float64),
        length=length.astype(np.int64),
    )


class RejaxTrainer:
    """Trains rejax PPO or SAC on the shaped gymnax env; evaluates on the canonical env."""

    def train(self, spec: RunSpec, objective: Objective, tracker: ScalarSink) -> TrainResult:
        """One training: `train_seeds` of one."""
        return self.train_seeds([spec], objective, [tracker])[0]

    def train_seeds(
        self, specs: Sequence[RunSpec], objective: Objective, trackers: Sequence[ScalarSink]
    ) -> list[TrainResult]:
        """Train every spec, those of one program together; each one's result, in order.

        Specs that differ only in their seeds, their budgets and in anything traced (the
        shape-free hyperparameters, the reward weights and alpha) are one program; what
        changes shapes (`programs`) makes another, trained after it. Members of one call
        share a schedule. Each result's `compile_wall_s` is its
        program's compilation (or its load from the persistent cache).
        """
        agents = [make_agent(spec, make_env(spec.env, reward="shaped")) for spec in specs]
        plans = [schedule(spec) for spec in specs]
        results: dict[int, TrainResult] = {}
        for program in programs(agents):
            for plan in dict.fromkeys(plans[i] for i in program):  # members run in lockstep
                members = [i for i in program if plans[i] == plan]
                trained = self._train_program(
                    [specs[i] for i in members],
                    [agents[i] for i in members],
                    plan,
                    objective,
                    [trackers[i] for i in members],
                )
                results.update(zip(members, trained, strict=True))
        return [results[i] for i in range(len(specs))]

    def _train_program(
        self,
        specs: Sequence[RunSpec],
        agents: Sequence[Any],
        plan: Schedule,
        objective: Objective,
        trackers: Sequence[ScalarSink],
    ) -> list[TrainResult]:
        """Trainings of one program, padded to `padded_size`; the padding's results dropped.

        A sweep then compiles a handful of programs, not one per pack size.
        """
        start = time.perf_counter()
        size = padded_size(len(agents))
        padding = [len(agents) - 1] * (size - len(agents))
        rows = [*range(len(agents)), *padding]
        stacked = stack_agents([agents[i] for i in rows])
        states = start_states([agents[i] for i in rows], [specs[i].seed for i in rows])
        units = jnp.int32(plan.units)
        train_epoch = _train_epoch.lower(type(agents[0]), stacked, states, units).compile()
        compile_s = time.perf_counter() - start
        checkpoints = []
        for _ in range(plan.epochs):
            states, checkpoint = train_epoch(stacked, states, units)
            checkpoints.append(checkpoint)
        every = plan.units * plan.unit_steps
        results = []
        for i, (spec, agent, tracker) in enumerate(zip(specs, agents, trackers, strict=True)):
            rollout = make_rollout(agent, make_env(spec.env, reward="canonical"))

            def evaluate(checkpoint: Any, seeds: tuple[int, ...], rollout: Any = rollout) -> Any:
                return episode_batch(rollout(checkpoint, reset_keys(seeds)))

            own = Checkpoints(spec, objective, tracker, evaluate, started=start)
            for k, checkpoint in enumerate(checkpoints):
                own.record((k + 1) * every, jax.tree.map(lambda x, i=i: x[i], checkpoint))
            result = own.result(plan.steps)
            save = functools.partial(_save_actor, result.selected_params)
            results.append(dataclasses.replace(result, save_policy=save, compile_wall_s=compile_s))
        return results


def programs(agents: Sequence[Any]) -> list[list[int]]:
    """The agents' indices grouped by program, in order of first appearance.

    One program: an equal pytree structure, static fields (shapes) included; never the
    budget (`make_agent`).
    """
    groups: list[tuple[Any, list[int]]] = []
    for i, agent in enumerate(agents):
        structure = jax.tree_util.tree_structure(agent)
        for known, members in groups:
            if known == structure:
                members.append(i)
                break
        else:
            groups.append((structure, [i]))
    return [members for _, members in groups]


def padded_size(n: int) -> int:
    """The program size for `n` trainings: the next power of two (1, 2, 4, 8, ...)."""
    return 1 << (n - 1).bit_length()


def checkpoint_template(agent: Any) -> Any:
    """A checkpoint of `agent`'s shapes (what flax reads a saved one into)."""
    return _checkpoint(agent, agent.init_state(jax.random.PRNGKey(0)), None)


def _save_actor(checkpoint: Any, path: Path) -> str:
    """The selected actor's parameters and observation statistics, flax's msgpack."""
    path.write_bytes(serialization.to_bytes(checkpoint))
    return POLICY_FORMAT
