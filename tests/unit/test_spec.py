"""Run-spec derivation and every bad input, on composed real configs."""

from __future__ import annotations

import dataclasses
import os

import pytest

from hpo_rs.algos.sbx_trainer import to_sbx_kwargs
from hpo_rs.run import prepare
from hpo_rs.spec import (
    PpoHyperparameters,
    build_run_spec,
    derive_seeds,
    gamma_from_one_minus,
    one_minus_from_gamma,
    resolve_episodes,
    resolve_step_scale,
)
from hpo_rs.typed import ConfigError


def test_gamma_conversion_round_trips():
    assert gamma_from_one_minus(0.001) == pytest.approx(0.999)
    assert one_minus_from_gamma(gamma_from_one_minus(0.17)) == pytest.approx(0.17)
    for bad in (0.0, 1.0, -0.1):
        with pytest.raises(ConfigError, match="one_minus_gamma"):
            gamma_from_one_minus(bad)


def test_paper_baselines(compose_config):
    ppo = build_run_spec(compose_config("algo=ppo"))
    assert ppo.algo.gamma == pytest.approx(0.999)
    hp = ppo.algo.hyperparameters
    assert isinstance(hp, PpoHyperparameters)
    assert (hp.batch_size, hp.n_steps, hp.n_epochs, hp.n_envs, hp.gae_lambda) == (
        64,
        1024,
        4,
        1,
        0.98,
    )
    assert ppo.budget_steps == 1_000_000 and ppo.evaluation.n_episodes == 128
    sac = build_run_spec(compose_config("algo=sac"))
    assert sac.algo.gamma == pytest.approx(0.99)
    assert sac.budget_steps == 500_000 and sac.algo.hyperparameters.net_arch == (400, 300)


def test_the_as_run_protocol_is_one_override(compose_config):
    spec = build_run_spec(compose_config("algo=ppo", "protocol=as_run"))
    assert spec.algo.hyperparameters.n_envs == 16 and spec.protocol == "as_run"
    assert spec.evaluation.fitness == "best_periodic"
    # SAC's baseline is the same on LunarLander under both (its search space is not).
    printed, run = (
        build_run_spec(compose_config("algo=sac", f"protocol={p}"))
        for p in ("as_printed", "as_run")
    )
    assert printed.algo == run.algo and printed.evaluation.fitness == "reevaluated"
    # each option also stands on its own
    alone = build_run_spec(compose_config("algo=sac", "evaluation.fitness=best_periodic"))
    assert alone.protocol == "as_printed" and alone.evaluation.fitness == "best_periodic"


def test_smoke_budget_scales_every_step_count(compose_config):
    sac = build_run_spec(compose_config("algo=sac", "budget=smoke"))
    hp = sac.algo.hyperparameters
    assert (sac.budget_steps, hp.learning_starts, sac.evaluation.every_steps) == (6000, 120, 300)
    ppo = build_run_spec(compose_config("algo=ppo", "budget=smoke"))
    assert (ppo.budget_steps, ppo.evaluation.every_steps) == (90_000, 7200)
    assert sac.evaluation.n_episodes == 8 and sac.evaluation.final_n_episodes == 16


def test_step_scale_lookup_order():
    table = {"default": 0.5, "sac": 0.1, "ant_sac": 0.01, "wipe": 0.2}
    assert resolve_step_scale(table, "ant", "sac", "b") == 0.01
    assert resolve_step_scale(table, "wipe", "sac", "b") == 0.2  # env before algo
    assert resolve_step_scale(table, "lunarlander", "sac", "b") == 0.1
    assert resolve_step_scale(table, "lunarlander", "ppo", "b") == 0.5
    with pytest.raises(ConfigError, match=r"`budget\.step_scale` of budget `b` has no entry"):
        resolve_step_scale({"sac": 0.1}, "lunarlander", "ppo", "b")


def test_evaluation_episodes_per_env(compose_config):
    assert resolve_episodes(20, "budget.eval_episodes", "wipe", "sac") == 20
    table = {"default": 128, "wipe": 20}
    assert resolve_episodes(table, "budget.eval_episodes", "wipe", "sac") == 20
    assert resolve_episodes(table, "budget.eval_episodes", "lunarlander", "sac") == 128
    with pytest.raises(ConfigError, match=r"`budget\.eval_episodes\.wipe` \(0\) must be >= 1"):
        resolve_episodes({"wipe": 0}, "budget.eval_episodes", "wipe", "sac")
    spec = build_run_spec(compose_config("env=wipe", "algo=sac"))  # the paper budget
    assert (spec.evaluation.n_episodes, spec.evaluation.final_n_episodes) == (20, 128)
    assert spec.evaluation.n_envs == 4  # the env's `evaluation_envs`
    assert build_run_spec(compose_config("algo=sac")).evaluation.n_episodes == 128


def test_config_is_not_mutated_and_seeds_are_derived(compose_config):
    cfg = compose_config("algo=sac", "budget=smoke", "seed=7")
    before = repr(cfg)
    spec = build_run_spec(cfg)
    assert repr(cfg) == before
    assert cfg["algo"]["learning_starts"] == 10000  # the config keeps the baseline's value
    assert spec.evaluation.eval_seeds == derive_seeds(7, 1, 8)
    assert set(spec.evaluation.eval_seeds).isdisjoint(spec.evaluation.final_seeds)
    assert (
        build_run_spec(compose_config("algo=sac", "budget=smoke", "seed=8")).evaluation.eval_seeds
        != spec.evaluation.eval_seeds
    )


def test_sbx_kwargs_map_names_once(compose_config):
    spec = build_run_spec(compose_config("algo=ppo"))
    kwargs = to_sbx_kwargs(spec.algo)
    assert kwargs["gamma"] == pytest.approx(0.999)
    assert kwargs["policy_kwargs"] == {"net_arch": [64, 64]}
    assert "one_minus_gamma" not in kwargs and "training_steps" not in kwargs
    assert {
        "n_steps",
        "batch_size",
        "gae_lambda",
        "clip_range",
        "ent_coef",
        "vf_coef",
        "n_epochs",
    } <= set(kwargs)
    sac = to_sbx_kwargs(build_run_spec(compose_config("algo=sac")).algo)
    assert (sac["tau"], sac["learning_starts"], sac["buffer_size"]) == (0.01, 10000, 1_000_000)
    import sbx

    for name in sac:
        assert name in sbx.SAC.__init__.__code__.co_varnames, name
    for name in kwargs:
        assert name in sbx.PPO.__init__.__code__.co_varnames, name


BAD_INPUTS = [
    (
        ["+env.reward.weights.fuel=1.0"],
        r"unknown reward term\(s\) \['fuel'\].*allowed terms: distance, legs, tilt, velocity",
    ),
    (
        ["env.reward.weights.distance=-1.0"],
        r"`env.reward.weights.distance` \(-1.0\) lies outside its range \[0.0, 10.0\]",
    ),
    (["algo.learning_rate=-0.001"], r"`algo.learning_rate` \(-0.001\) must be > 0"),
    (
        ["algo=ppo", "algo.batch_size=100"],
        r"`algo.batch_size` \(100\) must divide the rollout `algo.n_steps \* algo.n_envs` \(1024\)",
    ),
    (
        ["budget=smoke", "budget_steps=100"],
        r"`budget_steps` \(100\) is below one evaluation interval `algo.eval_every_steps` \(300",
    ),
    (["budget.eval_episodes=0"], r"`budget.eval_episodes` \(0\) must be >= 1"),
    (["budget.final_eval_episodes=0"], r"`budget.final_eval_episodes` \(0\) must be >= 1"),
    (["budget_steps=600000"], r"`budget_steps` \(600000\) must be in \[1, 500000\]"),
    (
        ["+algo.learning_rte=0.1"],
        r"unknown key\(s\) `algo.learning_rte`; allowed keys: .*learning_rate",
    ),
    (["evaluation.select=worst"], r"`evaluation.select` is 'worst'; allowed values: best, last"),
    (
        ["env.task_objective.direction=up"],
        r"`env.task_objective.direction` is 'up'; allowed values: maximize, minimize",
    ),
    (["algo.batch_size=1.5"], r"`algo.batch_size` must be an integer"),
    (["algo.one_minus_gamma=0"], r"`algo.one_minus_gamma` \(0.0\) must lie in \(0, 1\)"),
]


@pytest.mark.parametrize(("overrides", "message"), BAD_INPUTS)
def test_bad_input_is_a_clear_error(compose_config, overrides, message):
    with pytest.raises(ConfigError, match=message):
        build_run_spec(compose_config(*overrides))


def test_hyperparameter_dataclasses_are_frozen(compose_config):
    spec = build_run_spec(compose_config())
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.algo.hyperparameters.batch_size = 3  # type: ignore[misc]


def test_the_tasks_infeasible_and_invalid_errors_reach_the_sweeper_as_such():
    """hpo_rs's exceptions through the sweeper's reading of a Hydra job's return: an
    infeasible or invalid configuration is never retried; a crash is."""
    from hydra.core.utils import JobReturn, JobStatus
    from hydra_plugins.hpo_rs_sweeper.api import outcome_from_return

    from hpo_rs.typed import ConfigError, InfeasibleConfig

    def failed(error):
        job = JobReturn()
        job.status, job._return_value = JobStatus.FAILED, error
        return outcome_from_return(job, 1)

    infeasible = failed(InfeasibleConfig("unit_wiped_reward too small"))
    assert (infeasible.ok, infeasible.retryable) == (False, False)
    assert "InfeasibleConfig: unit_wiped_reward too small" == infeasible.error
    assert not failed(ConfigError("`algo.n_steps` must be > 0")).retryable
    assert failed(RuntimeError("nan")).retryable


def test_the_compilation_cache_is_kept_per_kind_of_cpu():
    """A cache on a shared file system never hands one CPU kind's programs to another."""
    from hpo_rs.records import host_key

    avx512 = "processor\t: 0\nflags\t\t: fpu sse2 avx2 avx512f\n"
    reordered = "processor\t: 0\nflags\t\t: avx512f avx2 sse2 fpu\n"
    older = "processor\t: 0\nflags\t\t: fpu sse2 avx2\n"
    assert host_key(avx512) == host_key(reordered)  # the features, not their order
    assert host_key(avx512) != host_key(older)
    assert host_key() == host_key()  # this machine: stable


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (("logger=wandb", "logger.mode=onlin"), r"`logger.mode` is 'onlin'; allowed: offline, "),
        (("logger=none", "logger.name=mlflow"), r"`logger.name` is 'mlflow'; allowed: none, "),
        (("+algo.n_minibatches=4",), r"`algo.n_minibatches` is a Brax option"),
    ],
)
def test_tracker_and_trainer_checks_refuse_before_training(compose_config, overrides, message):
    # the logger group and the trainer family's own rules, checked by prepare (the sweeper's
    # task check calls it before any job)
    with pytest.raises(ConfigError, match=message):
        prepare(compose_config("env=lunarlander", "algo=ppo", *overrides))


def test_the_cpu_isa_cap_joins_xla_flags_unless_the_user_set_one(monkeypatch):
    from hpo_rs.execution import cap_cpu_isa

    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_xnnpack=false")
    cap_cpu_isa("AVX2")
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_use_xnnpack=false --xla_cpu_max_isa=AVX2"
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_max_isa=AVX512")
    cap_cpu_isa("AVX2")
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_max_isa=AVX512"  # the user's own wins
    monkeypatch.delenv("XLA_FLAGS")
    cap_cpu_isa(None)
    assert "XLA_FLAGS" not in os.environ
    with pytest.raises(
        ConfigError, match=r"`xla_cpu_max_isa` is 'AVX3'; allowed: SSE4_2, .*AMX_FP16 or null"
    ):
        cap_cpu_isa("AVX3")


def test_execution_settings_are_their_own_typed_spec_and_every_layer_owns_its_keys(
    compose_config,
):
    """The task spec reads the training's keys; execution's are typed apart, and a key that
    no layer owns is refused, naming every allowed one."""
    from hpo_rs.execution import EXECUTION_KEYS, ExecutionSpec, build_execution_spec
    from hpo_rs.resolvers import LAYER_KEYS
    from hpo_rs.spec import TASK_KEYS

    config = compose_config("env=lunarlander", "algo=ppo", "logger=tensorboard")
    assert set(config) <= TASK_KEYS | EXECUTION_KEYS | LAYER_KEYS  # the composed config: all owned
    assert not TASK_KEYS & (EXECUTION_KEYS | LAYER_KEYS)
    assert build_execution_spec(config) == ExecutionSpec(
        logger=config["logger"],
        compilation_cache_dir=".cache/jax",
        xla_cpu_max_isa="AVX2",
        reuse_records=False,
        save_policy=True,
    )
    assert build_execution_spec({}) == ExecutionSpec()  # a hand-made config: the defaults
    # the training's spec is the same whatever the execution settings say
    quiet = {**config, "logger": {"name": "none"}, "save_policy": False, "xla_cpu_max_isa": None}
    assert build_run_spec(quiet) == build_run_spec(config)
    with pytest.raises(ConfigError, match=r"`save_policy` .*'maybe'"):
        prepare({**config, "save_policy": "maybe"})
    with pytest.raises(ConfigError, match=r"unknown top-level key\(s\) \['reuse_record'\]; allowed: .*reuse_records.*search_space"):  # fmt: skip
        prepare({**config, "reuse_record": True})
