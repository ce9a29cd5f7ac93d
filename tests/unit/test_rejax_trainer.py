"""The rejax trainer's mapping, schedule and programs, on real rejax agents (nothing trains)."""

from __future__ import annotations

import math

import pytest

from hpo_rs.algos.rejax_trainer import (
    REJAX_NAMES,
    make_agent,
    padded_size,
    programs,
    rejax_schedule,
    stack_agents,
    to_rejax_config,
)
from hpo_rs.envs import make_env
from hpo_rs.hyperparameters import SHAPE_HYPERPARAMETERS
from hpo_rs.run import prepare
from hpo_rs.typed import ConfigError

CARTPOLE = ("env=gymnax", "env.id=CartPole-v1", "budget=smoke", "algo.eval_every_steps=10000")


def _agent(compose_config, *overrides):
    spec = prepare(compose_config(*CARTPOLE, *overrides))
    return spec, make_agent(spec, make_env(spec.env, reward="shaped"))


def test_sb3s_names_reach_rejax_with_sb3s_meaning(compose_config):
    spec, agent = _agent(
        compose_config, "algo=ppo", "algo.n_envs=4", "algo.n_steps=128", "algo.batch_size=64"
    )
    config = to_rejax_config(spec.algo)
    assert (agent.num_envs, agent.num_steps, agent.num_epochs) == (4, 128, 10)
    assert agent.num_minibatches == 4 * 128 // 64  # SB3's batch size is a minibatch's size
    assert math.isclose(agent.gamma, 0.99) and agent.clip_eps == 0.2 and agent.vf_coef == 0.5
    assert config["agent_kwargs"] == {"activation": "tanh", "hidden_layer_sizes": (64, 64)}
    spec, sac = _agent(compose_config, "algo=sac", "env.id=Pendulum-v1", "algo.tau=0.02")
    assert math.isclose(sac.polyak, 0.98)  # rejax keeps 1 - tau of the target
    assert sac.fill_buffer == spec.algo.hyperparameters.learning_starts


@pytest.mark.parametrize(
    ("budget", "unit", "wanted", "expected"),
    [
        (5000, 2048, 2, (4096, 2)),
        (5000, 2048, 5, (4096, 2)),
        (9000, 1000, 3, (9000, 3)),
        (100, 2048, 4, (2048, 1)),
        (7000, 1000, 3, (7000, 1)),
    ],
)
def test_the_schedule_trains_whole_units_within_the_budget_in_equal_epochs(
    budget, unit, wanted, expected
):
    assert rejax_schedule(budget, unit, wanted) == expected


def test_configurations_that_differ_only_in_traced_values_share_one_program(compose_config):
    _, a = _agent(compose_config, "algo=ppo", "algo.learning_rate=0.001")
    _, b = _agent(compose_config, "algo=ppo", "env.reward.scale=3.0", "algo.gae_lambda=0.9")
    stacked = stack_agents([a, b])
    assert stacked.learning_rate.tolist() == pytest.approx([0.001, 3e-4])
    assert stacked.env_params.scale.tolist() == [1.0, 3.0]
    _, wide = _agent(compose_config, "algo=ppo", "algo.net_arch=[32,32]")
    with pytest.raises(
        ValueError, match=r"different programs cannot train together: \['actor', 'critic'\]$"
    ):
        stack_agents([a, wide])


def test_a_pack_is_grouped_into_programs_in_order_and_padded_to_powers_of_two(compose_config):
    _, a = _agent(compose_config, "algo=ppo", "algo.learning_rate=0.001")
    _, b = _agent(compose_config, "algo=ppo", "algo.vf_coef=0.3")
    _, wide = _agent(compose_config, "algo=ppo", "algo.net_arch=[32,32]")
    _, batch = _agent(compose_config, "algo=ppo", "algo.batch_size=128")
    assert programs([wide, a, batch, b, wide]) == [[0, 4], [1, 3], [2]]
    assert [padded_size(n) for n in (1, 2, 3, 4, 5, 8, 9, 24)] == [1, 2, 4, 4, 8, 8, 16, 32]


# a value other than the default of every hyperparameter rejax takes (SB3's names)
CHANGED = {
    "learning_rate": 0.01,
    "gae_lambda": 0.9,
    "clip_range": 0.3,
    "ent_coef": 0.05,
    "vf_coef": 0.3,
    "n_envs": 2,
    "n_steps": 1024,
    "n_epochs": 3,
    "normalize_observations": True,
    "batch_size": 32,
    "gradient_steps": 2,
    "learning_starts": 500,
    "buffer_size": 5000,
}


@pytest.mark.parametrize(
    ("algo", "name"),
    [(algo, name) for algo, names in sorted(REJAX_NAMES.items()) for name in sorted(names)],
)
def test_exactly_the_shape_hyperparameters_change_a_program(compose_config, algo, name):
    """What a packed sweep keeps apart (`pack.static`) is what rejax compiles apart."""
    env = ["env.id=Pendulum-v1"] if algo == "sac" else []
    _, base = _agent(compose_config, f"algo={algo}", *env)
    _, other = _agent(compose_config, f"algo={algo}", *env, f"++algo.{name}={CHANGED[name]}")
    assert (len(programs([base, other])) == 2) == (name in SHAPE_HYPERPARAMETERS)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (("algo=ppo", "+algo.normalize_advantage=false"), "rejax PPO .*always normalises"),
        (("algo=sac", "env.id=Pendulum-v1", "algo.train_freq=2"), "must be 1 for rejax SAC"),
        (("algo=ppo", "+algo.vec_env=subproc"), "`algo.vec_env` is an SBX option"),
    ],
)
def test_what_rejax_cannot_do_is_refused_naming_the_key(compose_config, overrides, message):
    with pytest.raises(ConfigError, match=message):
        prepare(compose_config(*CARTPOLE, *overrides))
