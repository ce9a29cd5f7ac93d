"""`make bench`: our harness against the bare upstream calls, measured side by side in one run.

(a) training throughput of `SbxTrainer` (evaluation time excluded) against a bare
    `sbx.<ALGO>(...).learn(...)` for the same steps; goal >= 0.95.
(b) our batched 128-episode evaluation against SB3's `evaluate_policy` on one env, same policy
    and episode count; goal >= 5x faster.
Not a test: timings vary with the machine; the ratios are what to compare.
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

import numpy as np
import sbx
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv

from hpo_rs.algos.sbx_trainer import SBX_ALGORITHMS, SbxTrainer, to_sbx_kwargs
from hpo_rs.envs import make_env
from hpo_rs.evaluation import evaluate_episodes
from hpo_rs.run import make_objective
from hpo_rs.spec import RunSpec, build_run_spec
from hpo_rs.tracking import NoTracker

CONF = Path(__file__).resolve().parents[2] / "conf"


def _spec(*overrides: str) -> RunSpec:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="config", overrides=list(overrides))
    return build_run_spec(OmegaConf.to_container(cfg, resolve=True))  # type: ignore[arg-type]


def bench_training(algo: str, steps: int, repeats: int) -> None:
    # One evaluation of one episode at the end: the harness's training loop is what we time.
    spec = _spec(
        f"algo={algo}",
        "budget=paper",
        f"budget_steps={steps}",
        f"algo.eval_every_steps={steps}",
        "budget.eval_episodes=1",
        "budget.final_eval_episodes=1",
        *(["algo.learning_starts=100"] if algo == "sac" else []),
    )
    objective = make_objective(spec)
    ours, bare = [], []
    for r in range(-1, repeats):  # r = -1 warms JAX's compilation caches, untimed; then interleaved
        result = SbxTrainer().train(spec, objective, NoTracker())
        ours.append(result.env_steps / (result.wall_s - result.eval_wall_s))
        start = time.perf_counter()
        env = DummyVecEnv(
            [partial(make_env, spec.env, reward="shaped")] * spec.algo.hyperparameters.n_envs
        )
        model = SBX_ALGORITHMS[algo](
            "MlpPolicy", env, seed=spec.seed + r + 1, verbose=0, **to_sbx_kwargs(spec.algo)
        )
        model.learn(total_timesteps=steps)
        bare.append(model.num_timesteps / (time.perf_counter() - start))
        if r < 0:
            ours.clear()
            bare.clear()
    o, b = float(np.median(ours)), float(np.median(bare))
    print(
        f"(a) {algo.upper()} training, {steps} steps x {repeats}: harness {o:,.0f} steps/s, "
        f"bare sbx {b:,.0f} steps/s, ratio {o / b:.3f} (goal >= 0.95)"
    )


def bench_evaluation(n_episodes: int, n_envs: int) -> None:
    spec = _spec("algo=sac")
    model = sbx.SAC(
        "MlpPolicy",
        DummyVecEnv([partial(make_env, spec.env, reward="canonical")]),
        seed=0,
        **to_sbx_kwargs(spec.algo),
    )
    policy = model.policy
    seeds = list(range(n_episodes))
    pool = [make_env(spec.env, reward="canonical") for _ in range(n_envs)]
    evaluate_episodes(
        lambda o: np.asarray(policy.predict(o, deterministic=True)[0]), pool, seeds[:n_envs]
    )  # warm jit
    start = time.perf_counter()
    batch = evaluate_episodes(
        lambda o: np.asarray(policy.predict(o, deterministic=True)[0]), pool, seeds
    )
    ours = time.perf_counter() - start
    single = DummyVecEnv([partial(make_env, spec.env, reward="canonical")])
    single.seed(0)
    evaluate_policy(
        model, single, n_eval_episodes=min(n_envs, n_episodes), deterministic=True
    )  # warm jit
    start = time.perf_counter()
    _returns, lengths = evaluate_policy(
        model, single, n_eval_episodes=n_episodes, deterministic=True, return_episode_rewards=True
    )
    theirs = time.perf_counter() - start
    print(
        f"(b) evaluation, {n_episodes} episodes (ours: mean length {batch.length.mean():.0f}, "
        f"SB3: {np.mean(lengths):.0f}): ours {ours:.2f} s on {n_envs} envs, SB3 evaluate_policy "
        f"{theirs:.2f} s on 1 env, speed-up {theirs / ours:.1f}x (goal >= 5x)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ppo-steps", type=int, default=16_384)
    parser.add_argument("--sac-steps", type=int, default=1_500)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=128)
    parser.add_argument("--eval-envs", type=int, default=32)
    args = parser.parse_args()
    bench_evaluation(args.episodes, args.eval_envs)
    bench_training("ppo", args.ppo_steps, args.repeats)
    bench_training("sac", args.sac_steps, args.repeats)


if __name__ == "__main__":
    main()
