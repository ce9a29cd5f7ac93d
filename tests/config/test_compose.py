"""Every config group option composes into a valid run spec; bad choices fail clearly."""

from __future__ import annotations

import itertools
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra.errors import ConfigCompositionException, MissingConfigException
from omegaconf.errors import InterpolationResolutionError

from hpo_rs.spec import build_run_spec

ROOT = Path(__file__).resolve().parents[2]
CONF = ROOT / "conf"


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def test_groups_have_the_promised_options():
    assert _options("env") == [
        "ant",
        "brax",
        "gymnasium",
        "gymnax",
        "humanoid",
        "lunarlander",
        "wipe",
    ]
    assert _options("scaling") == ["explicit", "implicit"]
    assert _options("algo") == ["ppo", "sac"]
    assert _options("objective") == ["multi", "single"]
    assert _options("budget") == ["demo", "paper", "small", "smoke"]
    assert _options("protocol") == ["as_printed", "as_run"]
    assert (CONF / "hydra" / "launcher" / "local.yaml").is_file()


# The study's (env, algo) pairs: those with a baseline file, conf/hparams/<env>_<algo>.yaml
# (brax_<algo>: the generic Brax env's defaults, composed below with a Brax env name).
PAIRS = [tuple(stem.split("_", 1)) for stem in _options("hparams") if not stem.startswith("brax_")]
COMBINATIONS = [
    (env, algo, *rest)
    for (env, algo), rest in itertools.product(
        PAIRS, itertools.product(_options("objective"), _options("budget"), _options("protocol"))
    )
]


def test_every_paper_env_has_a_baseline_and_any_other_pair_takes_the_library_defaults(
    compose_config,
):
    assert {e for e, _ in PAIRS} == set(_options("env")) - {"brax", "gymnasium", "gymnax"}
    assert {a for _, a in PAIRS} <= set(_options("algo"))
    # the study runs Wipe with SAC only; PPO composes with SB3's defaults (conf/algo/ppo.yaml)
    wipe_ppo = compose_config("env=wipe", "algo=ppo")["algo"]
    assert (wipe_ppo["n_steps"], wipe_ppo["n_epochs"]) == (2048, 10)
    brax = compose_config("env=brax", "env.name=hopper", "algo=ppo")
    assert brax["algo"] == {**compose_config("env=ant", "algo=ppo")["algo"]}
    assert (brax["env"]["name"], brax["env"]["id"]) == ("hopper", "hopper")
    named = ("env.id=Pendulum-v1", "env.name=pendulum", "algo=sac")  # no resolver here
    gymnax = compose_config("env=gymnax", *named)
    assert gymnax["algo"] == compose_config("env=gymnasium", *named)["algo"]  # SB3's defaults
    assert (gymnax["env"]["adapter"], gymnax["env"]["trainer"]) == ("gymnax", "rejax")


@pytest.mark.parametrize(("env", "algo", "objective", "budget", "protocol"), COMBINATIONS)
def test_every_combination_composes_and_validates(
    compose_config, env, algo, objective, budget, protocol
):
    cfg = compose_config(
        f"env={env}",
        f"algo={algo}",
        f"objective={objective}",
        f"budget={budget}",
        f"protocol={protocol}",
    )
    spec = build_run_spec(cfg)
    assert (
        spec.env.name,
        spec.algo.name,
        spec.objective.name,
        spec.budget_name,
        spec.protocol,
    ) == (env, algo, objective, budget, protocol)
    assert spec.budget_steps == spec.max_budget_steps >= spec.evaluation.every_steps


@pytest.mark.parametrize(
    ("override", "group"),
    [
        ("env=mars", "env"),
        ("algo=dqn", "algo"),
        ("budget=huge", "budget"),
        ("protocol=mine", "protocol"),
    ],
)
def test_unknown_group_option_names_the_allowed_ones(compose_config, override, group):
    with pytest.raises((ConfigCompositionException, MissingConfigException)) as err:
        compose_config(override)
    text = str(err.value)
    assert group in text
    for option in _options(group):
        assert option in text


def test_unknown_key_without_plus_is_rejected_by_hydra(compose_config):
    with pytest.raises(ConfigCompositionException, match="fuel"):
        compose_config("env.reward.weights.fuel=1.0")


def test_no_machine_paths_in_config_or_code():
    pattern = re.compile(r"/home/|/Users/|~/|/scratch/")
    offenders = [
        str(p)
        for d in ("conf", "hpo_rs", "launchers", "analysis")
        for p in (ROOT / d).rglob("*")
        if p.suffix in {".py", ".yaml"} and pattern.search(p.read_text())
    ]
    assert offenders == []


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        ("hpo_rs", ("launchers", "analysis", "hydra_plugins")),
        ("analysis", ("hpo_rs", "launchers", "hydra_plugins")),
        ("launchers", ("hpo_rs", "analysis")),
    ],
)
def test_package_boundaries(package, forbidden):
    pattern = re.compile(rf"^\s*(from|import)\s+({'|'.join(forbidden)})\b", re.MULTILINE)
    offenders = [str(p) for p in (ROOT / package).rglob("*.py") if pattern.search(p.read_text())]
    assert offenders == []


def test_sweeper_plugin_namespace_is_discoverable_from_a_subprocess(tmp_path):
    code = (
        "from hydra.core.plugins import Plugins; import hydra_plugins, pkgutil; "
        "print(sorted(m.name for m in pkgutil.iter_modules(hydra_plugins.__path__)))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True
    )
    assert "hpo_rs_sweeper" in out.stdout


EXPERIMENTS = sorted(
    str(p.relative_to(CONF / "experiment").with_suffix(""))
    for p in (CONF / "experiment").rglob("*.yaml")
)
PAPER_BEST = [e for e in EXPERIMENTS if e.startswith("paper_best/")]
LANDSCAPES = [e for e in EXPERIMENTS if e.startswith("landscape/")]


@pytest.mark.parametrize("experiment", PAPER_BEST)
def test_every_paper_best_preset_composes_and_validates(compose_config, experiment):
    spec = build_run_spec(compose_config(f"experiment={experiment}"))
    assert experiment.endswith(f"{spec.env.name}_{spec.algo.name}")


def test_the_landscapes_are_the_protocols_nine_grids():
    assert LANDSCAPES == [
        f"landscape/{hp}_{w}"
        for hp in ("gae_lambda", "gamma", "learning_rate")
        for w in ("distance", "tilt", "velocity")
    ]


@pytest.mark.parametrize("experiment", LANDSCAPES)
def test_every_landscape_sweeps_its_grid_with_the_basic_sweeper(compose_sweeper, experiment):
    sweeper = compose_sweeper(f"experiment={experiment}")
    assert sweeper["_target_"] == "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"
    hp, weight = experiment.removeprefix("landscape/").rsplit("_", 1)
    key = {"gamma": "algo.one_minus_gamma"}.get(hp, f"algo.{hp}")
    params = sweeper["params"]
    assert list(params) == [key, f"env.reward.weights.{weight}", "seed"]
    hp_values = [float(v) for v in params[key].split(",")]
    weights = [float(v) for v in params[f"env.reward.weights.{weight}"].split(",")]
    assert len(hp_values) == len(weights) == 100 and params["seed"] == "0,1,2,3,4,5,6,7,8,9"
    assert weights[0] == 0.0 and weights[-1] == 10.0 and weights[1] == pytest.approx(10 / 99)
    ratios = np.diff(np.log(hp_values)) if hp != "gae_lambda" else np.diff(hp_values)
    assert np.allclose(ratios, ratios[0])  # geometric for gamma and lr, linear for lambda
    # the published grids (1 - gamma in 1e-4..0.2; lr 1e-5..1e-2; lambda 0.8..1)
    bounds = {"gamma": (1e-4, 0.2), "learning_rate": (1e-5, 1e-2), "gae_lambda": (0.8, 1.0)}
    assert (hp_values[0], hp_values[-1]) == pytest.approx(bounds[hp])


def test_a_landscape_grid_is_sized_by_its_config(compose_sweeper, compose_config):
    sweeper = compose_sweeper(
        "experiment=landscape/gamma_tilt", "landscape.points=3", "landscape.seeds=[4,5]"
    )
    assert sweeper["params"]["algo.one_minus_gamma"].split(",") == [
        repr(float(v)) for v in np.geomspace(1e-4, 0.2, 3)
    ]
    assert sweeper["params"]["seed"] == "4,5"
    with pytest.raises(Exception, match=r"`landscape.hyperparameter` is .tau.; allowed: gamma"):
        compose_sweeper("experiment=landscape/gamma_tilt", "landscape.hyperparameter=tau")
    # a training of the grid is a plain LunarLander PPO run spec
    spec = build_run_spec(compose_config("experiment=landscape/gamma_tilt"))
    assert (spec.env.name, spec.algo.name) == ("lunarlander", "ppo")
    assert spec.protocol == "as_run" and spec.algo.hyperparameters.n_envs == 16  # as published


@pytest.mark.parametrize(
    ("overrides", "minutes", "cpus"),
    [
        # 10 min start-up + 2 x 1e6 steps / 1,100 steps/s
        (("env=lunarlander", "algo=ppo"), 10 + math.ceil(2 * 1e6 / 1100 / 60), 1),
        # smoke budget: 1,000 Wipe steps at 30 steps/s, 6 CPUs for 5 env processes
        (("env=wipe", "algo=sac", "budget=smoke"), math.ceil(10 + 2 * 1000 / 30 / 60), 6),
        # one job trains all 3 seeds
        (
            ("env=ant", "algo=ppo", "hydra.sweeper.seeds.mode=all"),
            math.ceil(10 + 3 * 2 * 5242880 / 8000 / 60),
            8,
        ),
        # a packed job: 4 trials of one seed each
        (
            ("env=lunarlander", "algo=ppo", "hydra.sweeper.pack.size=4"),
            10 + math.ceil(4 * 2 * 1e6 / 1100 / 60),
            1,
        ),
    ],
)
def test_slurm_profiles_size_jobs_from_the_budget(compose_launcher, overrides, minutes, cpus):
    for profile in ("slurm", "slurm_gpu"):
        launcher = compose_launcher(f"hydra/launcher={profile}", *overrides)
        assert (launcher["timeout_min"], launcher["cpus_per_task"]) == (minutes, cpus)


def test_paper_best_presets_hold_the_papers_values(compose_config):
    sac = build_run_spec(compose_config("experiment=paper_best/lunarlander_sac"))
    assert sac.algo.gamma == pytest.approx(0.98862) and sac.algo.hyperparameters.tau == 0.077154
    assert dict(sac.env.reward.weights) == {
        "distance": 5.9019,
        "velocity": 2.6915,
        "tilt": 1.1028,
        "legs": 5.4652,
    }
    ppo = build_run_spec(compose_config("experiment=paper_best/lunarlander_ppo"))
    assert ppo.algo.hyperparameters.n_envs == 16 and ppo.env.reward.weights["distance"] == 3.0786


def test_paper_best_presets_of_brax_and_wipe(compose_config):
    ant = build_run_spec(compose_config("experiment=paper_best/ant_sac"))
    assert ant.env.reward.scale == 7.4478 and ant.algo.gamma == pytest.approx(0.98297)
    assert sum(ant.env.reward.effective_weights.values()) == pytest.approx(2.5)
    humanoid = build_run_spec(compose_config("experiment=paper_best/humanoid_ppo"))
    assert humanoid.objective.name == "multi" and humanoid.env.reward.weights["forward"] == 9.2875
    assert humanoid.algo.hyperparameters.batch_size == 512
    wipe = build_run_spec(compose_config("experiment=paper_best/wipe_sac"))
    assert wipe.algo.gamma == pytest.approx(0.83018)
    assert wipe.env.reward.weights["arm_limit_collision_penalty"] == -83.086


def test_help_offers_the_users_groups_and_only_existing_options():
    out = subprocess.run(
        [sys.executable, "-m", "hpo_rs", "--help"], capture_output=True, text=True, timeout=120
    ).stdout
    assert out.startswith("hpo_rs: one RL training")
    internal_groups = ("hparams", "protocol_variant", "protocol_scaling", "reward_scaling")
    for internal in (*internal_groups, "campaign:"):
        assert f"\n{internal}" not in out
    groups = dict(
        re.findall(
            r"^(env|algo|search|objective|budget|protocol|scaling|logger):\s+(.+(?:\n {16}.+)*)",
            out,
            re.M,
        )
    )
    assert set(groups) == {
        "env",
        "algo",
        "search",
        "objective",
        "budget",
        "protocol",
        "scaling",
        "logger",
    }
    for group, text in groups.items():
        plain = re.sub(r"\s+", " ", re.sub(r"\([^)]*\)", "", text))  # no notes, one line
        options = re.findall(r"(?:^|, ?)([a-z_]+)", plain.strip())
        on_disk = {p.stem for p in (CONF / group).glob("*.yaml")}
        assert options and set(options) <= on_disk, (group, options, on_disk)
        assert on_disk <= set(options), (group, "an option the help does not offer")


PPO_SPACE = {  # protocol.md section 3, written out here independently of conf/
    "algo.learning_rate": "tag(log, interval(1e-6, 1e-2))",
    "algo.one_minus_gamma": "tag(log, interval(0.001, 0.2))",
    "algo.gae_lambda": "interval(0.8, 1.0)",
    "algo.clip_range": "interval(0.1, 0.4)",
    "algo.ent_coef": "interval(0.0, 0.1)",
    "algo.vf_coef": "interval(0.3, 0.7)",
}
SAC_SPACE = {
    "algo.learning_rate": "tag(log, interval(1e-6, 1e-2))",
    "algo.one_minus_gamma": "tag(log, interval(0.001, 0.2))",
    "algo.tau": "tag(log, interval(0.001, 0.1))",
}


def test_a_sweeps_seeds_and_brackets_are_its_sweep_budgets_not_the_tasks(
    compose_sweeper, compose_config
):
    """conf/sweep_budget/<budget>.yaml sizes the sweep; the task's `budget` knows nothing of it."""
    small = compose_sweeper("algo=sac", "budget=small")
    assert small["seeds"]["values"] == [5, 6, 7] and small["limits"]["brackets"] == 5
    one = compose_sweeper("algo=ppo", "budget=small", "sweep_budget.seeds=[9]")
    assert one["seeds"]["values"] == [9] and one["limits"]["brackets"] == 8
    config = compose_config("algo=ppo", "budget=small")
    assert "seeds" not in config["budget"] and "brackets" not in config["budget"]
    build_run_spec(config)  # the task builds without the sweep's layer
    # a budget with no sweep budget: a training still composes; a sweep says what to add
    build_run_spec(compose_config("budget=small", "~sweep_budget"))
    with pytest.raises(
        InterpolationResolutionError,
        match=r"no sweep budget for `budget=small`: add conf/sweep_budget/small\.yaml",
    ):
        compose_sweeper("budget=small", "~sweep_budget")
    with pytest.raises(
        InterpolationResolutionError,
        match=r"`sweep_budget.brackets` of budget `small` has no entry for `sac`",
    ):
        compose_sweeper("algo=sac", "budget=small", "~sweep_budget.brackets.sac")


@pytest.mark.parametrize(
    ("env", "algo", "direction", "full", "quantum", "batch", "brackets"),
    [
        ("lunarlander", "ppo", "minimize", 1_000_000, 1024 * 1, 64, 50),  # n_steps x n_envs
        ("lunarlander", "sac", "minimize", 500_000, 1, 256, 30),  # SAC: one step of n_envs
        ("ant", "ppo", "maximize", 5_242_880, 2048 * 5 * 32, 2048, 50),  # batch x unroll x mb
        ("humanoid", "sac", "maximize", 5_242_880, 64, 1024, 30),
        ("wipe", "sac", "maximize", 1_250_000, 5, 256, 30),
    ],
)
def test_the_composed_sweeper_node_is_the_protocols(
    compose_sweeper, env, algo, direction, full, quantum, batch, brackets
):
    sweeper = compose_sweeper(f"env={env}", f"algo={algo}", "search=hpo")
    assert sweeper["direction"] == direction
    assert (sweeper["fidelity"]["max"], sweeper["fidelity"]["quantum"]) == (full, quantum)
    assert sweeper["fidelity"]["eta"] == 3 and sweeper["limits"]["brackets"] == brackets
    assert sweeper["seeds"]["values"] == [5, 6, 7]
    space = dict(sweeper["params"])
    assert space.pop("algo.batch_size") == {
        "type": "categorical",
        "choices": [batch // 2, batch, 2 * batch],
    }
    assert space == (PPO_SPACE if algo == "ppo" else SAC_SPACE)
