"""`protocol=as_run` composes what produced the published data; `as_printed` the paper's text.

Compared field by field with the `config` column of the published CSV (../shared/reference;
skips where absent): the base/base row of each (env, algo) for the baseline, and every
optimised row's hyperparameters for the search space. The published dicts mix conventions
(gamma or 1 - gamma, SB3 or Brax names); the mapping below is written from the authors' code.
"""

from __future__ import annotations

import ast
import csv
import re
from pathlib import Path
from typing import Any

import pytest

from hpo_rs.spec import build_run_spec

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"
EVALUATIONS = REFERENCE / "optimisation_experiments" / "optimisation_evaluation_results.csv"
pytestmark = pytest.mark.skipif(
    not EVALUATIONS.is_file(), reason=f"published reference data not found at {REFERENCE}"
)

PAIRS = {  # our (env, algo) -> the study's environment id
    ("lunarlander", "ppo"): "lunar",
    ("lunarlander", "sac"): "lunar",
    ("ant", "ppo"): "ant",
    ("ant", "sac"): "ant",
    ("humanoid", "ppo"): "humanoid",
    ("humanoid", "sac"): "humanoid",
    ("wipe", "sac"): "wipe",
}
# our hyperparameter -> the published key (model_kwargs, or top level with a leading '/')
SBX_KEYS = {
    "learning_rate": "learning_rate",
    "batch_size": "batch_size",
    "n_steps": "n_steps",
    "n_epochs": "n_epochs",
    "gae_lambda": "gae_lambda",
    "ent_coef": "ent_coef",
    "vf_coef": "vf_coef",
    "clip_range": "clip_range",
    "tau": "tau",
    "train_freq": "train_freq",
    "gradient_steps": "gradient_steps",
    "learning_starts": "learning_starts",
    "buffer_size": "buffer_size",
    "n_envs": "/num_envs",
    "training_steps": "/total_timesteps",
}
BRAX_KEYS = {
    "learning_rate": "learning_rate",
    "batch_size": "batch_size",
    "n_steps": "unroll_length",
    "n_minibatches": "num_minibatches",
    "n_epochs": "num_updates_per_batch",
    "gae_lambda": "gae_lambda",
    "ent_coef": "entropy_cost",
    "vf_coef": "vf_cost",
    "clip_range": "clipping_epsilon",
    "tau": "tau",
    "gradient_steps": "grad_updates_per_step",
    "learning_starts": "min_replay_size",
    "buffer_size": "max_replay_size",
    "normalize_observations": "normalize_observations",
    "n_envs": "num_envs",
    "training_steps": "/num_timesteps",
}
WEIGHTS = {  # the published reward_shape key -> our weight
    "lunar": {
        "distance_rew_weight": "distance",
        "velocity_rew_weight": "velocity",
        "angle_rew_weight": "tilt",
        "leg_rew_weight": "legs",
    },
    "ant": {
        "forward_reward_weight": "forward",
        "healthy_reward": "healthy",
        "ctrl_cost_weight": "ctrl",
    },
    "wipe": None,  # robosuite's own names
}
WEIGHTS["humanoid"] = WEIGHTS["ant"]


def _published_rows() -> list[dict[str, Any]]:
    with EVALUATIONS.open() as handle:
        return [dict(row, config=ast.literal_eval(row["config"])) for row in csv.DictReader(handle)]


@pytest.fixture(scope="module")
def published() -> list[dict[str, Any]]:
    return _published_rows()


def _row(published, env: str, algo: str, hpo: str, rpo: str) -> list[dict[str, Any]]:
    return [
        r
        for r in published
        if (r["environment"], r["algorithm"], r["hpo"], r["rpo"]) == (env, algo, hpo, rpo)
    ]


def _gamma(value: float) -> float:
    """The published discount in either convention (values below 0.5 are 1 - gamma)."""
    return 1 - value if value < 0.5 else value


@pytest.mark.parametrize(("env", "algo"), sorted(PAIRS))
def test_as_run_gives_the_published_baseline(compose_config, published, env, algo):
    study_env = PAIRS[env, algo]
    config = _row(published, study_env, algo, "base", "base")[0]["config"]
    kwargs = config["model_kwargs"]
    spec = build_run_spec(compose_config(f"env={env}", f"algo={algo}", "protocol=as_run"))
    hp = spec.algo.hyperparameters
    keys = BRAX_KEYS if spec.env.trainer == "brax" else SBX_KEYS
    compared = []
    for ours, theirs in keys.items():
        value = config.get(theirs[1:]) if theirs.startswith("/") else kwargs.get(theirs)
        if value is None or not hasattr(hp, ours):
            continue
        assert getattr(hp, ours) == pytest.approx(value), (ours, theirs)
        compared.append(ours)
    discount = kwargs.get("gamma", kwargs.get("discounting"))
    assert spec.algo.gamma == pytest.approx(_gamma(discount))
    assert len(compared) >= 6, compared  # the mapping found the published fields
    names = WEIGHTS[study_env]
    shape = {k: v for k, v in config["reward_shape"].items() if k != "reward_scaling"}
    weights = {names[k] if names else k: v for k, v in shape.items()}
    assert dict(spec.env.reward.weights) == pytest.approx(weights)
    alpha = kwargs.get("reward_scaling", config["reward_shape"].get("reward_scaling", 1.0))
    assert spec.env.reward.scale == pytest.approx(alpha)


def _space(sweeper: dict[str, Any], key: str) -> tuple[float, float] | set[int]:
    text = sweeper["params"][key]
    if isinstance(text, dict):  # derived entries are structured
        if text["type"] == "categorical":
            return set(text["choices"])
        return float(text["lower"]), float(text["upper"])
    if text.startswith("choice("):
        return {int(v) for v in re.findall(r"\d+", text)}
    low, high = re.findall(r"interval\(([^,]+), ([^)]+)\)", text)[0]
    return float(low), float(high)


SEARCHES = {"base": "hpo", "dehb": "combined", "rs": "combined_rs"}  # of dehb/<rpo>


@pytest.mark.parametrize(("env", "algo", "rpo"), [(*p, r) for p in sorted(PAIRS) for r in SEARCHES])
def test_as_run_search_space_holds_every_published_incumbent(
    compose_sweeper, published, env, algo, rpo
):
    rows = _row(published, PAIRS[env, algo], algo, "dehb", rpo)
    assert rows  # the study ran every dehb/<rpo> cell of every pair
    search = f"search={SEARCHES[rpo]}"
    sweeper = compose_sweeper(f"env={env}", f"algo={algo}", "protocol=as_run", search)
    printed = compose_sweeper(f"env={env}", f"algo={algo}", search)
    rates = [r["config"]["model_kwargs"]["learning_rate"] for r in rows]
    batches = {r["config"]["model_kwargs"]["batch_size"] for r in rows}
    low, high = _space(sweeper, "algo.learning_rate")  # type: ignore[misc]
    assert low <= min(rates) and max(rates) <= high
    assert batches <= _space(sweeper, "algo.batch_size")  # type: ignore[operator]
    if algo == "sac":  # the code's bound, 1e-3; the paper prints 1e-2
        assert (high, _space(printed, "algo.learning_rate")[1]) == (1e-3, 1e-2)  # type: ignore[index]
    if (env, algo) in {("lunarlander", "ppo"), ("wipe", "sac")}:  # choices not of the baseline
        assert _space(sweeper, "algo.batch_size") != _space(printed, "algo.batch_size")
    if (env, algo) == ("lunarlander", "ppo"):  # most published incumbents lie outside the text's
        assert not batches <= _space(printed, "algo.batch_size")  # type: ignore[operator]


def test_as_run_sets_the_sweepers_rules_and_each_stands_alone(compose_sweeper, compose_config):
    run = compose_sweeper("env=ant", "algo=sac", "protocol=as_run", "search=combined_rs")
    printed = compose_sweeper("env=ant", "algo=sac", "search=combined_rs")
    assert (run["incumbent"], printed["incumbent"]) == ("any_fidelity", "full_budget")
    # dehb/rs on Brax SAC: alpha stays in DEHB's space as run, drawn with the weights as printed
    assert "env.reward.scale" in run["params"] and "env.reward.scale" not in run["random_weights"]
    assert "env.reward.scale" in printed["random_weights"]
    assert "env.reward.scale" not in printed["params"]
    alone = compose_sweeper("env=ant", "algo=sac", "search=combined_rs", "search.alpha=searched")
    assert alone["params"] == run["params"] | {
        "algo.learning_rate": alone["params"]["algo.learning_rate"]
    }
    with pytest.raises(Exception, match=r"`search.alpha` is 'both'; allowed: drawn, searched"):
        compose_sweeper("env=ant", "algo=sac", "search=combined_rs", "search.alpha=both")
    assert compose_config("protocol=as_run")["evaluation"]["fitness"] == "best_periodic"


def test_as_run_inverts_humanoids_normalisation_as_the_studys_code_did(compose_config):
    def norm(*overrides: str) -> str:
        cfg = compose_config("env=humanoid", "algo=sac", *overrides)
        return str(build_run_spec(cfg).env.reward.normalization)

    assert (norm(), norm("scaling=implicit")) == ("l1", "none")
    assert (norm("protocol=as_run"), norm("protocol=as_run", "scaling=implicit")) == ("none", "l1")
    ant = compose_config("env=ant", "algo=sac", "protocol=as_run")  # Ant's test was right
    assert build_run_spec(ant).env.reward.normalization == "l1"
