"""`make bench`, Wipe: our Gymnasium env against robosuite's raw env, and training throughput.

(a) env steps per second of `make_env(env=wipe)` (our wrappers: flat float32 observations,
    seeded RNG swap on reset, terminated/truncated split, amount-wiped objective) against the
    raw robosuite env, same actions, resets included, measured interleaved; goal >= 0.97.
(b) SBX SAC training throughput (evaluation excluded) with 1 env in-process and with 1 and 2
    envs in subprocesses (the paper's baseline runs 5).
Not a test: timings vary with the machine; compare the ratio and the three rates.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from hpo_rs.algos.sbx_trainer import SbxTrainer
from hpo_rs.envs import make_env
from hpo_rs.envs.wipe import make_robosuite_wipe
from hpo_rs.run import make_objective
from hpo_rs.spec import RunSpec, build_run_spec
from hpo_rs.tracking import NoTracker

CONF = Path(__file__).resolve().parents[2] / "conf"


def _spec(*overrides: str) -> RunSpec:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["env=wipe", "algo=sac", *overrides])
    return build_run_spec(OmegaConf.to_container(cfg, resolve=True))  # type: ignore[arg-type]


# Episode k resets with seed k on both sides (ours: reset(seed=k); raw: np.random.seed(k), as
# our reset lends robosuite that stream), so both step through identical states (the identity
# test checks the rewards bit for bit) and pay for the same number of resets.


def _run_ours(env, actions) -> float:  # type: ignore[no-untyped-def]
    episode = 0
    env.reset(seed=episode)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            episode += 1
            env.reset(seed=episode)
    return len(actions) / (time.perf_counter() - start)


def _run_raw(env, actions) -> float:  # type: ignore[no-untyped-def]
    episode = 0
    np.random.seed(episode)
    env.reset()
    start = time.perf_counter()
    for action in actions:
        _, _, done, _ = env.step(action)
        if done:
            episode += 1
            np.random.seed(episode)
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def bench_env(steps: int, repeats: int) -> None:
    spec = _spec().env
    ours, raw = make_env(spec, reward="shaped"), make_robosuite_wipe(spec, None)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (steps, 6)).astype(np.float32)
    _run_ours(ours, actions[:200]), _run_raw(raw, actions[:200])  # warm numba / caches
    rates_ours, rates_raw = [], []
    for _ in range(repeats):  # interleaved, so drifts in machine load hit both alike
        rates_ours.append(_run_ours(ours, actions))
        rates_raw.append(_run_raw(raw, actions))
    o, r = float(np.median(rates_ours)), float(np.median(rates_raw))
    print(
        f"(a) Wipe env, {steps} random-action steps x {repeats} (resets included): ours "
        f"{o:.1f} steps/s, raw robosuite {r:.1f} steps/s, ratio {o / r:.3f} (goal >= 0.97)"
    )


def bench_training(steps: int) -> None:
    for n_envs, vec_env in ((1, "dummy"), (1, "subproc"), (2, "subproc")):
        spec = _spec(
            f"budget_steps={steps}",
            f"algo.eval_every_steps={steps}",
            f"algo.n_envs={n_envs}",
            f"algo.vec_env={vec_env}",
            "budget.eval_episodes=1",
            "budget.final_eval_episodes=1",
            "evaluation.n_envs=1",
        )
        result = SbxTrainer().train(spec, make_objective(spec), NoTracker())
        rate = result.env_steps / (result.wall_s - result.eval_wall_s)
        print(
            f"(b) Wipe SAC training, {n_envs} env(s) ({vec_env}), {result.env_steps} steps: "
            f"{rate:.1f} env steps/s (env creation and JIT compilation included)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--env-steps", type=int, default=2_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--train-steps", type=int, default=2_000)
    args = parser.parse_args()
    bench_env(args.env_steps, args.repeats)
    bench_training(args.train_steps)


if __name__ == "__main__":
    main()
