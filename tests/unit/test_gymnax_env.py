"""The gymnax adapter (`env=gymnax`): named terms beside the own reward, all in JAX.

Real gymnax envs, real jitted programs: the probe that refuses a broken terms function
before anything trains, the shaped reward computed here from the transition's terms, and
weights that are inputs of one program, not constants of many.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import pytest

from hpo_rs.envs import complete_env, make_env
from hpo_rs.envs.gymnax_env import shaped_env
from hpo_rs.run import prepare
from hpo_rs.typed import ConfigError

CARTPOLE = ("env=gymnax", "env.id=CartPole-v1", "algo=ppo", "budget=smoke")


def _env(**reward):
    return {"name": "cartpole_v1", "adapter": "gymnax", "id": "CartPole-v1", "reward": reward}


def test_the_own_reward_is_a_term_and_a_terms_functions_terms_join_it_at_weight_zero():
    alone = complete_env(_env())["reward"]
    assert alone["weights"] == {"reward": 1.0} and alone["base_weights"] == {"reward": 1.0}
    shaped = complete_env(_env(terms_fn="jax_terms:cart_terms", defaults={"upright": 2.0}))
    reward = shaped["reward"]
    assert reward["base_weights"] == {"reward": 1.0, "centre": 0.0, "upright": 0.0}
    assert reward["weights"] == {"reward": 1.0, "centre": 0.0, "upright": 2.0}
    # the paper's rule: [0, 10^n] above the default's magnitude; [0, 10] for a default of 0
    assert reward["ranges"] == {
        "reward": [0.0, 10.0],
        "centre": [0.0, 10.0],
        "upright": [0.0, 10.0],
    }


def test_an_unknown_id_is_refused_with_the_close_ones():
    with pytest.raises(
        ConfigError, match=r"`env.id` 'CartPol-v1' is no gymnax .*did you mean: CartPole-v1"
    ):
        complete_env({**_env(), "id": "CartPol-v1"})


@pytest.mark.parametrize(
    ("function", "message"),
    [
        ("not_a_mapping", r"returned ArrayImpl; it must return a non-empty mapping"),
        ("a_vector", r"term 'position' has shape \(4,\); a term must be a scalar"),
        ("not_finite", r"term 'log_speed' is not a finite number on the probe's 16 random steps"),
        (
            "not_traceable",
            r"does not run under jax.jit .*ConcretizationTypeError|TracerBoolConversionError",
        ),
        ("own_name", r"returns a term 'reward': that name is the env's own reward"),
        ("no_such_function", r"module 'jax_terms' has no function 'no_such_function'"),
    ],
)
def test_a_broken_terms_function_is_refused_naming_it_before_any_training(
    compose_config, function, message
):
    config = compose_config(*CARTPOLE, f"env.reward.terms_fn=jax_terms:{function}")
    with pytest.raises(ConfigError, match=message):
        prepare(config)


def _transitions(task, n=40):
    """n steps of random actions: (own reward, shaped reward, terms of the function)."""
    env, params = task.env, task.params
    obs, state = env.reset(jax.random.PRNGKey(3), params)
    out = []
    for key in jax.random.split(jax.random.PRNGKey(4), n):
        action = env.action_space(params).sample(key)
        before = state.obs
        obs, state, shaped, own, done, info = env.transition(key, state, action, params)
        terms = env.function(before, action, obs, info) if env.function else {}
        out.append((float(own), float(shaped), {k: float(v) for k, v in terms.items()}))
        if bool(done):
            obs, state = env.reset(key, params)
    return out


def _spec(compose_config, *overrides):
    return prepare(
        compose_config(*CARTPOLE, "env.reward.terms_fn=jax_terms:cart_terms", *overrides)
    )


def test_at_the_base_weights_the_shaped_reward_is_the_own_reward_bit_for_bit(compose_config):
    task = make_env(_spec(compose_config).env, reward="shaped")
    steps = _transitions(task)
    assert all(shaped == own for own, shaped, _ in steps)
    assert all(terms["centre"] != 0 and terms["upright"] != 0 for _, _, terms in steps)


def test_the_shaped_reward_is_alpha_times_the_weighted_terms(compose_config):
    spec = _spec(
        compose_config,
        "+env.reward.weights.reward=0.5",
        "+env.reward.weights.centre=3.0",
        "+env.reward.weights.upright=2.0",
        "env.reward.scale=1.5",
    )
    for own, shaped, terms in _transitions(make_env(spec.env, reward="shaped")):
        expected = 1.5 * (0.5 * own + 3.0 * terms["centre"] + 2.0 * terms["upright"])
        assert math.isclose(shaped, expected, rel_tol=1e-5, abs_tol=1e-6)


def test_weights_and_alpha_are_inputs_of_one_program_not_constants_of_many(compose_config):
    heavy = _spec(compose_config, "+env.reward.weights.centre=5.0", "env.reward.scale=2.0")
    light = _spec(compose_config)
    a, b = make_env(heavy.env, reward="shaped"), make_env(light.env, reward="shaped")
    assert a.env is b.env  # one static env: the weights live in the parameters
    step = jax.jit(a.env.transition)
    key = jax.random.PRNGKey(0)
    _, state = a.env.reset(key, a.params)
    action = jnp.int32(1)
    rewards = {float(step(key, state, action, p.params)[2]) for p in (a, b)}
    assert len(rewards) == 2  # the weights reached the program ...
    assert step._cache_size() == 1  # ... which compiled once


def test_the_canonical_env_has_the_default_weights(compose_config):
    spec = _spec(
        compose_config, "+env.reward.defaults.upright=2.0", "+env.reward.weights.upright=7.0"
    )
    canonical = make_env(spec.env, reward="canonical")
    weights = dict(zip(canonical.env.terms, canonical.params.weights.tolist(), strict=True))
    assert weights == {"reward": 1.0, "centre": 0.0, "upright": 2.0}


def test_one_env_object_per_distinct_env():
    assert shaped_env("CartPole-v1", "{}", None) is shaped_env("CartPole-v1", "{}", None)
    assert shaped_env("CartPole-v1", "{}", None) is not shaped_env("Acrobot-v1", "{}", None)
