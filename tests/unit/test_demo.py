"""The demo's verdict: better or worse only beyond the final evaluations' noise."""

from __future__ import annotations

import math

import pytest

from launchers.demo import estimate, verdict


def _record(value: float, std: float, episodes: int) -> dict[str, float]:
    return {"objective_value": value, "o_goal_std": std, "n_episodes": episodes}


def test_estimate_averages_seeds_and_combines_their_episode_errors() -> None:
    got = estimate([_record(300.0, 40.0, 16), _record(500.0, 80.0, 64)])
    assert got.mean == 400.0
    assert got.per_seed == (300.0, 500.0)
    # each seed's standard error is std / sqrt(episodes): 10 and 10; the mean's is sqrt(200) / 2
    assert got.error == pytest.approx(math.sqrt(200.0) / 2)


@pytest.mark.parametrize(
    ("incumbent", "baseline", "direction", "word"),
    [
        (300.0, 400.0, "minimize", "better"),  # 100 below, noise 2 * hypot(10, 10) = 28.3
        (390.0, 400.0, "minimize", "not distinguishable"),
        (450.0, 400.0, "minimize", "worse"),
        (450.0, 400.0, "maximize", "better"),
        (380.0, 400.0, "maximize", "not distinguishable"),
    ],
)
def test_verdict_needs_more_than_two_standard_errors(
    incumbent: float, baseline: float, direction: str, word: str
) -> None:
    ours = estimate([_record(incumbent, 40.0, 16)])
    base = estimate([_record(baseline, 40.0, 16)])
    assert verdict(ours, base, direction).startswith(word)


@pytest.mark.parametrize(
    ("demo", "trainer"), [("mountaincar", "rejax"), ("mountaincar-sbx", "sbx")]
)
def test_the_main_demo_shapes_mountaincar_and_its_baseline_is_the_own_reward(
    compose_config, demo, trainer
):
    from hpo_rs.run import prepare
    from launchers.demo import DEMOS

    spec = prepare(compose_config(*DEMOS[demo]))
    assert spec.env.id == "MountainCar-v0" and spec.algo.name == "ppo"
    assert spec.env.trainer == trainer  # the vectorised path and the SBX one: one task
    # the baseline: SB3's PPO defaults on the environment's own reward, judged by it
    assert dict(spec.env.reward.weights) == {"reward": 1.0, "energy": 0.0}
    assert spec.env.task_objective.name == "return"
    hp = spec.algo.hyperparameters
    assert (hp.learning_rate, hp.n_steps, hp.batch_size, hp.n_epochs) == (3e-4, 2048, 64, 10)
    assert spec.max_budget_steps == 50_000


def test_the_vectorised_demo_packs_its_trials_and_searches_no_shape(compose_sweeper):
    from launchers.demo import DEMOS

    sweeper = compose_sweeper(*DEMOS["mountaincar"])
    assert sweeper["pack"]["size"] == 9 and sweeper["pack"]["static"] == []
    assert sweeper["warm_workers"] is True  # workers keep their programs from job to job
    assert not compose_sweeper(*DEMOS["mountaincar-sbx"])["warm_workers"]  # a process a job
    assert "algo.batch_size" not in sweeper["params"]  # fixed: one program at every budget
    assert {"algo.learning_rate", "++env.reward.weights.energy"} <= set(sweeper["params"])
