"""The rejax trainer's epochs are rejax's own training, from one program at every budget."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpo_rs.algos.rejax_trainer import (
    _train_epoch,
    make_agent,
    programs,
    schedule,
    stack_agents,
    start_states,
)
from hpo_rs.envs import make_env
from hpo_rs.run import prepare

TINY = (
    "env=gymnax",
    "env.id=CartPole-v1",
    "budget=smoke",
    "algo=ppo",
    "algo.n_steps=32",
    "algo.batch_size=16",
    "algo.n_epochs=2",
)


def test_agents_of_every_budget_are_one_program(compose_config):
    spec = prepare(compose_config(*TINY))
    task = make_env(spec.env, reward="shaped")
    budgets = [dataclasses.replace(spec, budget_steps=b) for b in (96, 128, 1000)]
    agents = [make_agent(s, task) for s in budgets]
    assert programs(agents) == [[0, 1, 2]]
    plans = [schedule(s) for s in budgets]
    assert [p.steps for p in plans] == [96, 128, 992]  # whole rollouts of 32, within budget
    assert all(p.steps % (p.units * p.unit_steps) == 0 for p in plans)


@pytest.mark.slow
@pytest.mark.parametrize("budget", [128, 192])
def test_the_epochs_give_rejaxs_own_training_at_the_same_key(compose_config, budget):
    spec = prepare(compose_config(*TINY))
    every_64 = dataclasses.replace(spec.evaluation, every_steps=64)
    spec = dataclasses.replace(spec, budget_steps=budget, evaluation=every_64)
    agent = make_agent(spec, make_env(spec.env, reward="shaped"))
    plan = schedule(spec)
    assert plan.epochs > 1 and plan.units > 1  # several calls of several iterations
    stacked = stack_agents([agent])
    states = start_states([agent], [7])
    ours = []
    for _ in range(plan.epochs):
        states, checkpoint = _train_epoch(type(agent), stacked, states, jnp.int32(plan.units))
        ours.append(checkpoint)
    # rejax's own loop over the whole budget, its callback the trainer's (the actor's params)
    whole = agent.replace(total_timesteps=plan.steps, eval_freq=plan.units * plan.unit_steps)
    _, theirs = jax.jit(whole.train)(jax.random.PRNGKey(7))
    assert len(jax.tree.leaves(theirs)[0]) == plan.epochs
    for k, checkpoint in enumerate(ours):
        for mine, upstream in zip(
            jax.tree.leaves(checkpoint), jax.tree.leaves(theirs), strict=True
        ):
            np.testing.assert_allclose(np.asarray(mine)[0], np.asarray(upstream)[k], atol=1e-5)
