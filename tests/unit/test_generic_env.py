"""The generic Gymnasium adapter (`env=gymnasium env.id=...`) on real MuJoCo and classic envs."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from hpo_rs.envs import make_env
from hpo_rs.envs.reward_terms import paper_range
from hpo_rs.resolvers import env_name
from hpo_rs.run import prepare
from hpo_rs.typed import ConfigError

USER_TERMS = "user_terms"  # tests/unit/user_terms.py, on sys.path beside this file


@pytest.fixture
def generic(compose_config):
    def _spec(env_id, *overrides, algo="sac"):
        config = compose_config("env=gymnasium", f"env.id={env_id}", f"algo={algo}", *overrides)
        return prepare(config)

    return _spec


def _rewards(env, n_steps, seed):
    """Rewards and infos of a seeded random-action rollout with resets."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    out = []
    for _ in range(n_steps):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        out.append((reward, info))
        if terminated or truncated:
            env.reset()
    return out


@pytest.mark.parametrize("env_id", ["Hopper-v5", "HalfCheetah-v5", "Pusher-v5"])
def test_default_weights_give_the_env_reward_bit_for_bit(generic, env_id):
    spec = generic(env_id)

    upstream = _rewards(gym.make(env_id), 1000, seed=3)
    for reward in ("shaped", "canonical"):
        ours = _rewards(make_env(spec.env, reward=reward), 1000, seed=3)
        assert [r for r, _ in ours] == [r for r, _ in upstream]  # bit for bit


def test_the_discovered_terms_are_the_info_reward_keys_with_the_paper_ranges(generic):
    spec = generic("Hopper-v5")
    assert list(spec.env.reward.weights) == ["reward_forward", "reward_ctrl", "reward_survive"]
    assert set(spec.env.reward.weights.values()) == {1.0}
    assert dict(spec.env.reward.ranges) == dict.fromkeys(spec.env.reward.weights, (0.0, 10.0))
    assert spec.env.name == "hopper_v5"
    assert env_name("ALE/Pong-v5") == "ale_pong_v5"


@pytest.mark.parametrize("alpha", [1.0, 0.5, 2.0])
def test_a_weight_re_weights_its_term_and_alpha_scales_only_the_training_reward(generic, alpha):
    spec = generic(
        "HalfCheetah-v5", "+env.reward.weights.reward_ctrl=3.5", f"env.reward.scale={alpha}"
    )
    upstream = _rewards(gym.make("HalfCheetah-v5"), 200, seed=1)
    ours = _rewards(make_env(spec.env, reward="shaped"), 200, seed=1)
    expected = [alpha * (r + 2.5 * float(info["reward_ctrl"])) for r, info in upstream]
    np.testing.assert_allclose([r for r, _ in ours], expected, rtol=1e-12)
    canonical = _rewards(make_env(spec.env, reward="canonical"), 200, seed=1)
    assert [r for r, _ in canonical] == [r for r, _ in upstream]


def test_an_env_without_an_adapter_is_named_with_the_known_ones(generic):
    from hpo_rs.envs.registry import complete_env, env_adapter

    known = (
        "known: lunarlander, wipe, gymnasium, brax, gymnax (your own environment: "
        "env=gymnasium env.id=<id>, env=brax env.name=<name> or env=gymnax env.id=<id>)"
    )
    with pytest.raises(ConfigError) as err:
        complete_env({"name": "mine", "adapter": "mujoco"})
    assert str(err.value) == f"`env.adapter` of env `mine` is 'mujoco'; {known}"
    spec = dataclasses.replace(generic("Hopper-v5").env, name="mine", adapter=None)
    with pytest.raises(ConfigError) as err:
        env_adapter(spec)
    assert str(err.value) == f"`env.adapter` of env `mine` is 'mine'; {known}"


def test_the_constructor_arguments_pass_through(generic):
    spec = generic("HalfCheetah-v5", "+env.kwargs.ctrl_cost_weight=0.05")
    env = make_env(spec.env, reward="shaped")
    env.reset(seed=0)
    action = np.full(6, 0.5, dtype=np.float32)
    _, _, _, _, info = env.step(action)
    assert info["reward_ctrl"] == pytest.approx(-0.05 * float(np.sum(action**2)))


def test_the_objective_is_the_own_unshaped_return_by_default(generic):
    spec = generic("Hopper-v5", "+env.reward.weights.reward_survive=0.0")
    env = make_env(spec.env, reward="shaped")
    env.reset(seed=0)
    env.action_space.seed(0)
    own, shaped, done = 0.0, 0.0, False
    while not done:
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        shaped += float(reward)
        own += float(reward) + float(info["reward_survive"])  # the weight-0 term back in
        done = terminated or truncated
    assert info["o_goal"] == pytest.approx(own)
    assert info["o_goal"] != pytest.approx(shaped)


def test_a_terms_function_adds_terms_beside_the_own_reward(generic):
    fn = f"{USER_TERMS}:speed"
    spec = generic("MountainCar-v0", f"env.reward.terms_fn={fn}", algo="ppo")
    assert dict(spec.env.reward.weights) == {"reward": 1.0, "speed": 0.0}
    upstream = _rewards(gym.make("MountainCar-v0"), 300, seed=2)
    default = _rewards(make_env(spec.env, reward="shaped"), 300, seed=2)
    assert [r for r, _ in default] == [r for r, _ in upstream]
    spec = generic(
        "MountainCar-v0", f"env.reward.terms_fn={fn}", "+env.reward.weights.speed=10.0", algo="ppo"
    )
    env = make_env(spec.env, reward="shaped")
    env.reset(seed=2)
    env.action_space.seed(2)
    _, reward, _, _, _ = env.step(2)
    raw = gym.make("MountainCar-v0")
    raw.reset(seed=2)
    next_obs, own, *_ = raw.step(2)
    assert reward == pytest.approx(own + 10.0 * abs(float(next_obs[1])))


def test_the_shipped_energy_example_loads(generic):
    spec = generic("MountainCar-v0", "env.reward.terms_fn=hpo_rs.examples.mountain_car:energy")
    assert list(spec.env.reward.weights) == ["reward", "energy"]
    assert spec.env.reward.ranges["energy"] == (0.0, 10.0)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ("env.id=Hoper-v5",),
            "`env.id` is 'Hoper-v5': Environment `Hoper` doesn't exist. Did you mean: `Hopper`?; "
            "close matches: Hopper-v5, Hopper-v4, Hopper-v3, Hopper-v2",
        ),
        (
            ("env.id=CartPole-v1",),
            "env `CartPole-v1` reports no reward terms: no `info` key starts with 'reward_' (its "
            "keys: none). List the terms (`env.reward.terms: [...]`) or, for a Gymnasium env, "
            "give a terms function (`env.reward.terms_fn: package.module:function`)",
        ),
        (
            ("env.reward.terms=[reward_forward,reward_speed]",),
            "`env.reward.terms` names ['reward_speed'], which env `HalfCheetah-v5` does not "
            "report in `info`; its keys: ['reward_ctrl', 'reward_forward', 'x_position', "
            "'x_velocity']",
        ),
        (  # the residual's numbers: test_reward_terms.py; here where and when it is found
            ("env.reward.terms=[reward_forward]",),
            "env `HalfCheetah-v5`: the reward terms do not sum to the reward at probe step 0: ",
        ),
        (
            ("+env.reward.ranges.reward_ctrl=[5.0,1.0]",),
            "`env.reward.ranges.reward_ctrl` is [5.0, 1.0]; it must be [low, high] with low <= "
            "high",
        ),
        (
            ("+env.reward.weights.reward_survive=1.0",),
            "`env.reward.weights` names term(s) ['reward_survive'] that the environment does not "
            "have; its terms: reward_forward, reward_ctrl ('reward_survive': did you mean "
            "'reward_ctrl'?)",
        ),
        (
            ("+env.reward.weights.reward_ctrl=20.0",),
            "`env.reward.weights.reward_ctrl` (20.0) lies outside its range [0.0, 10.0]",
        ),
        (
            ("+env.reward.defaults.reward_run=0.5",),
            "`env.reward.defaults` names term(s) ['reward_run'] that the environment does not "
            "have; its terms: reward_forward, reward_ctrl ('reward_run': did you mean "
            "'reward_ctrl'?)",
        ),
        (
            ("+env.reward.ranges.speed=[0.0,1.0]",),  # nothing close: no hint
            "`env.reward.ranges` names term(s) ['speed'] that the environment does not have; "
            "its terms: reward_forward, reward_ctrl",
        ),
        (
            ("env.reward.terms_fn=user_terms:not_a_number",),
            "term 'speed' of `user_terms:not_a_number` is 'fast': not a number (a string)",
        ),
        (
            ("env.reward.terms_fn=user_terms:not_a_mapping",),
            "terms function `user_terms:not_a_mapping` returned float; it must return a mapping "
            "term -> number",
        ),
        (
            ("env.reward.terms_fn=user_terms:names_the_own_reward",),
            "terms function `user_terms:names_the_own_reward` returned a term 'reward': that name "
            "is the environment's own reward; name the function's terms otherwise",
        ),
        (
            ("env.reward.terms_fn=user_terms:omits_a_term",),
            "the terms changed at probe step 6: missing ['height'], new []; every step must "
            "report the same terms (terms function `user_terms:omits_a_term`)",
        ),
        (
            ("env.reward.terms_fn=user_terms:raises",),
            "terms function `user_terms:raises` raised at probe step 0: ZeroDivisionError: "
            "division by zero in the user's code",
        ),
        (
            ("env.reward.terms_fn=user_terms:nowhere",),
            "`env.reward.terms_fn`: module 'user_terms' has no function 'nowhere'",
        ),
        (
            ("env.reward.terms_fn=no_such_module:f",),
            "`env.reward.terms_fn`: cannot import module 'no_such_module': No module named "
            "'no_such_module'",
        ),
        (
            ("env.reward.terms_fn=user_terms:speed", "env.reward.terms=[reward]"),
            "`env.reward.terms` and `env.reward.terms_fn` exclude each other: the terms come "
            "from `info` or from the function",
        ),
        (
            ("env.task_objective.name=distance",),
            "`env.task_objective.name` is 'distance'; allowed for a generic env: return, info, "
            "function",
        ),
        (
            ("env.task_objective.name=info",),
            "`env.task_objective.name: info` needs `env.task_objective.key`",
        ),
        (
            ("+env.options.foo=1",),
            "env `halfcheetah_v5` takes no `env.options`, got ['foo']; the environment's own "
            "constructor arguments go in `env.kwargs`",
        ),
        (
            ("env.reward.normalization=robosuite",),
            "`env.reward.normalization` is 'robosuite'; allowed: none, l1",
        ),
    ],
)
def test_bad_input_is_one_config_error_before_any_training(compose_config, overrides, message):
    """Word for word: the message is what the user reads to fix the config."""
    env_id = next((o for o in overrides if o.startswith("env.id=")), "env.id=HalfCheetah-v5")
    rest = [o for o in overrides if not o.startswith("env.id=")]
    if any("terms_fn" in o for o in rest):
        env_id = "env.id=MountainCar-v0"
    config = compose_config("env=gymnasium", env_id, "algo=ppo", *rest)
    with pytest.raises(ConfigError) as err:
        prepare(config)
    if message.endswith(": "):  # a prefix: the rest is measured
        assert str(err.value).startswith(message)
    else:
        assert str(err.value) == message


def test_an_info_objective_aggregates_its_key(generic):
    spec = generic(
        "HalfCheetah-v5",
        "env.task_objective.name=info",
        "env.task_objective.key=x_position",
        "env.task_objective.aggregate=last",
        "+env.max_episode_steps=50",
    )
    env = make_env(spec.env, reward="canonical")
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        done = terminated or truncated
    assert info["o_goal"] == info["x_position"]


def test_a_function_objective_sees_the_episode(generic):
    spec = generic(
        "MountainCar-v0",
        "env.task_objective.name=function",
        f"env.task_objective.function={USER_TERMS}:final_position",
        f"env.reward.terms_fn={USER_TERMS}:speed",
        "env.max_episode_steps=30",
        algo="ppo",
    )
    env = make_env(spec.env, reward="canonical")
    env.reset(seed=0)
    for _ in range(30):
        *_, truncated, info = env.step(0)
    assert truncated and info["o_goal"] == 30.0


@pytest.mark.parametrize(
    ("default", "bounds"),
    [
        (1.0, (0.0, 10.0)),
        (0.5, (0.0, 1.0)),
        (50.0, (0.0, 100.0)),
        (-10.0, (-100.0, 0.0)),
        (0.0, (0.0, 10.0)),
    ],
)
def test_the_paper_range_rule(default, bounds):
    assert paper_range(default) == bounds


def test_a_generic_env_composes_with_the_library_defaults(compose_config):
    ppo = compose_config("env=gymnasium", "env.id=Hopper-v5", "algo=ppo")["algo"]
    assert (ppo["n_steps"], ppo["batch_size"], ppo["n_epochs"], ppo["one_minus_gamma"]) == (
        2048,
        64,
        10,
        0.01,
    )
    sac = compose_config("env=gymnasium", "env.id=Hopper-v5", "algo=sac")["algo"]
    assert (sac["learning_starts"], sac["tau"], sac["batch_size"]) == (100, 0.005, 256)
    # a preset still wins key by key: the paper's LunarLander PPO baseline
    lunar = compose_config("env=lunarlander", "algo=ppo")["algo"]
    assert (lunar["n_steps"], lunar["n_epochs"], lunar["one_minus_gamma"]) == (1024, 4, 0.001)


def test_the_record_names_the_discovered_terms_and_every_weight_used(generic):
    from hpo_rs.envs.registry import env_adapter

    spec = generic("Hopper-v5", "+env.reward.weights.reward_ctrl=2.0")
    assert env_adapter(spec.env).reward_facts(spec.env) == {
        "terms": ["reward_forward", "reward_ctrl", "reward_survive"],
        "base_weights": {"reward_forward": 1.0, "reward_ctrl": 1.0, "reward_survive": 1.0},
        "default_weights": {"reward_forward": 1.0, "reward_ctrl": 1.0, "reward_survive": 1.0},
        "effective_weights": {"reward_forward": 1.0, "reward_ctrl": 2.0, "reward_survive": 1.0},
    }


def test_l1_normalisation_rescales_a_generic_envs_weights_to_the_norm(generic):
    """`none` and `l1` are the generic envs' normalisations: 3 * w / (1 + 2 + 1) each."""
    from hpo_rs.envs.registry import env_adapter

    spec = generic(
        "Hopper-v5",
        "env.reward.normalization=l1",
        "+env.reward.l1_norm=3.0",
        "+env.reward.weights.reward_ctrl=2.0",
    )
    facts = env_adapter(spec.env).reward_facts(spec.env)
    assert facts["effective_weights"] == {
        "reward_forward": 0.75,
        "reward_ctrl": 1.5,
        "reward_survive": 0.75,
    }


def test_an_info_term_that_is_no_number_is_refused_naming_it(generic):
    import user_terms  # registers the user's env TextInfo-v0

    assert user_terms.TextInfo
    with pytest.raises(ConfigError) as err:
        generic("TextInfo-v0", algo="ppo")
    assert str(err.value) == "`info['reward_height']` is 'high': not a number (a string)"


def test_a_terms_function_sees_the_step_before_and_after_its_action_and_info(generic):
    """`push` reads every argument; the own reward's weight is changed too (3 = 1 + 2)."""
    fn = "env.reward.terms_fn=user_terms:push"
    weights = ("+env.reward.weights.push=2.0", "+env.reward.weights.reward=3.0")
    spec = generic("MountainCar-v0", fn, *weights, algo="ppo")
    env = make_env(spec.env, reward="shaped")
    shaping = [w for w in env.spec.additional_wrappers if w.name == "ShapedTerms"]
    assert [w.kwargs for w in shaping] == [{"weights": {"reward": 3.0, "push": 2.0}}]
    raw = gym.make("MountainCar-v0")
    env.reset(seed=4)
    raw_obs, _ = raw.reset(seed=4)
    for action in [2, 2, 0, 1, 0, 2]:
        _, reward, *_ = env.step(action)
        next_obs, own, _, _, info = raw.step(action)
        move = (action - 1.0) * (float(next_obs[0]) - float(raw_obs[0])) + len(info)
        assert reward == pytest.approx(own + 2.0 * own + 2.0 * move, rel=1e-12)
        raw_obs = next_obs


def test_training_reads_only_the_listed_terms_of_each_steps_info(generic):
    import user_terms  # registers the user's env NotedInfo-v0

    assert user_terms.NotedInfo
    spec = generic(
        "NotedInfo-v0", "env.reward.terms=[reward_a]", "+env.reward.weights.reward_a=2.5"
    )
    env = make_env(spec.env, reward="shaped")
    env.reset(seed=0)
    assert [env.step(0)[1] for _ in range(3)] == [2.5] * 3  # 1 + (2.5 - 1) x 1; the note unread


def test_the_probe_runs_episodes_of_the_configured_length(generic):
    import user_terms  # registers the user's env TiresAfterTen-v0

    assert user_terms.TiresAfterTen
    assert list(generic("TiresAfterTen-v0", "+env.max_episode_steps=10").env.reward.weights) == [
        "reward_a"
    ]
    with pytest.raises(ConfigError, match="do not sum to the reward at probe step 10: "):
        generic("TiresAfterTen-v0", "+env.max_episode_steps=11")
    # its constructor's arguments and the term's weight in the reward, both in the probe too
    spec = generic(
        "TiresAfterTen-v0",
        "+env.max_episode_steps=20",
        "+env.kwargs.steps=20",
        "+env.kwargs.weight=0.5",
        "+env.reward.defaults.reward_a=0.5",
    )
    assert dict(spec.env.reward.base_weights) == {"reward_a": 0.5}
    # each of the three is part of what decides the terms (the probe's cache key): in this
    # process the probe above ran, and it must run again when any one of them changes
    lasting = ("+env.max_episode_steps=20", "+env.reward.defaults.reward_a=0.5")
    with pytest.raises(ConfigError, match="probe step 10: "):
        generic("TiresAfterTen-v0", *lasting, "+env.kwargs.steps=10", "+env.kwargs.weight=0.5")
    with pytest.raises(ConfigError, match="probe step 0: "):
        generic(
            "TiresAfterTen-v0",
            "+env.max_episode_steps=20",
            "+env.kwargs.steps=20",
            "+env.kwargs.weight=0.5",
        )
    with pytest.raises(ConfigError, match="probe step 20: "):
        generic(
            "TiresAfterTen-v0",
            "+env.max_episode_steps=21",
            "+env.kwargs.steps=20",
            "+env.kwargs.weight=0.5",
            "+env.reward.defaults.reward_a=0.5",
        )


def test_the_probe_steps_seeded_random_actions_from_a_seeded_reset(compose_config):
    """A residual's numbers are the probe's first step, repeated here by hand: reset seed 0,
    action space seed 0."""
    env = gym.make("HalfCheetah-v5")
    env.reset(seed=0)
    env.action_space.seed(0)
    _, reward, _, _, info = env.step(env.action_space.sample())
    forward = float(info["reward_forward"])
    config = compose_config(
        "env=gymnasium", "env.id=HalfCheetah-v5", "algo=ppo", "env.reward.terms=[reward_forward]"
    )
    with pytest.raises(ConfigError) as err:
        prepare(config)
    assert str(err.value).startswith(
        "env `HalfCheetah-v5`: the reward terms do not sum to the reward at probe step 0: "
        f"reward {reward:.6g}, terms reward_forward={forward:.6g} (base weights "
        f"{{'reward_forward': 1.0}}), residual {reward - forward:.6g}. Fix: "
    )


def test_an_info_term_that_appears_later_is_refused_at_its_step(generic):
    import user_terms  # registers the user's env GainsATerm-v0

    assert user_terms.GainsATerm
    with pytest.raises(ConfigError) as err:
        generic("GainsATerm-v0")
    assert str(err.value) == (
        "the terms changed at probe step 4: missing [], new ['reward_b']; every step must "
        "report the same terms"
    )


@pytest.mark.parametrize(
    ("overrides", "ending"),
    [
        (  # seven ids are close: the five closest are named
            ("env.id=Humanoid-v9",),
            "; close matches: Humanoid-v5, Humanoid-v4, Humanoid-v3, Humanoid-v2, "
            "HumanoidStandup-v5",
        ),
        (("env.id=Xyzzy-v0",), "Environment `Xyzzy` doesn't exist."),  # none close: no hint
        (
            ("+env.kwargs.bogus=1",),
            "'bogus' was raised from the environment creator for HalfCheetah-v5 with kwargs "
            "({'bogus': 1})",
        ),
        (  # two unknown terms, each with its own hint
            ("+env.reward.weights.reward_survive=1.0", "+env.reward.weights.reward_forwar=1.0"),
            "its terms: reward_forward, reward_ctrl ('reward_survive': did you mean "
            "'reward_ctrl'?; 'reward_forwar': did you mean 'reward_forward'?)",
        ),
    ],
)
def test_what_gymnasium_refuses_is_named_with_the_nearest_ids(compose_config, overrides, ending):
    env_id = next((o for o in overrides if o.startswith("env.id=")), "env.id=HalfCheetah-v5")
    rest = [o for o in overrides if not o.startswith("env.id=")]
    with pytest.raises(ConfigError) as err:
        prepare(compose_config("env=gymnasium", env_id, "algo=ppo", *rest))
    message = str(err.value)
    if "kwargs" in overrides[0]:
        assert message.startswith("`env.kwargs` {'bogus': 1} for `HalfCheetah-v5`: ")
    elif "env.id" in overrides[0]:
        assert message.startswith(f"`env.id` is {env_id.split('=')[1]!r}: ")
    assert message.endswith(ending)
