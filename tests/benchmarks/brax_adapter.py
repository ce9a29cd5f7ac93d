"""`make bench`, Brax: our adapter against calling `brax.training.agents.ppo.train` directly,
and what the shared JAX compilation cache saves per job.

(a) Ant PPO training throughput (env steps per second; our periodic evaluation excluded) of
    `BraxTrainer` against a bare `ppo.train` with the same arguments; both after a warm-up
    run, so both read their compiled programs from the same persistent cache; goal >= 0.95.
(b) seconds per job of a tiny Ant PPO training through `python -m hpo_rs`: with an empty
    compilation cache, with the cache a previous job filled, and two seeds in one job.
Not a test: timings vary with the machine; compare the ratio and the savings.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from hpo_rs.algos.base import evaluation_count
from hpo_rs.algos.brax_trainer import BraxTrainer, to_brax_kwargs
from hpo_rs.envs import make_env
from hpo_rs.run import make_objective, use_compilation_cache
from hpo_rs.spec import RunSpec, build_run_spec
from hpo_rs.tracking import NoTracker

ROOT = Path(__file__).resolve().parents[2]
TINY = [
    "env=ant",
    "algo=ppo",
    "budget=smoke",
    "env.max_episode_steps=100",
    "budget.eval_episodes=8",
    "budget.final_eval_episodes=8",
    "algo.n_envs=8",
    "algo.batch_size=8",
    "algo.n_minibatches=4",
    "algo.eval_every_steps=10240",
    "budget_steps=1280",
]


def _spec(*overrides: str) -> RunSpec:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=list(overrides))
    return build_run_spec(OmegaConf.to_container(cfg, resolve=True))  # type: ignore[arg-type]


def bench_throughput(steps: int, n_envs: int) -> None:
    from brax.training.agents.ppo import train as ppo

    spec = _spec(
        "env=ant",
        "algo=ppo",
        f"budget_steps={steps}",
        f"algo.n_envs={n_envs}",
        f"algo.batch_size={n_envs}",
        "algo.n_minibatches=8",
        f"algo.eval_every_steps={steps // 4}",
        "budget.eval_episodes=16",
        "budget.final_eval_episodes=16",
        "env.max_episode_steps=200",
    )
    objective = make_objective(spec)
    kwargs = {
        "environment": make_env(spec.env, reward="shaped"),
        "num_timesteps": spec.budget_steps,
        "episode_length": spec.env.max_episode_steps,
        "num_evals": evaluation_count(spec) + 1,
        "seed": spec.seed,
        "run_evals": False,
        **to_brax_kwargs(spec.algo),
    }
    ours, bare = [], []
    for repeat in range(3):  # the first of each warms the compilation cache, untimed
        result = BraxTrainer().train(spec, objective, NoTracker())
        start = time.perf_counter()
        ppo.train(**kwargs)
        bare_s = time.perf_counter() - start
        if repeat:
            ours.append(result.env_steps / (result.wall_s - result.eval_wall_s))
            bare.append(result.env_steps / bare_s)
    o, b = sum(ours) / len(ours), sum(bare) / len(bare)
    print(
        f"(a) Brax Ant PPO ({spec.env.options['backend']}), {steps} steps, {n_envs} envs, "
        f"cache warm: ours {o:,.0f} steps/s (evaluation excluded), bare ppo.train "
        f"{b:,.0f} steps/s, ratio {o / b:.3f} (goal >= 0.95)"
    )


def _job(cache: Path, out: Path, *extra: str) -> float:
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    start = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "hpo_rs",
            *TINY,
            *extra,
            f"compilation_cache_dir={cache}",
            f"hydra.run.dir={out}",
        ],
        check=True,
        capture_output=True,
        env=env,
        cwd=ROOT,
    )
    return time.perf_counter() - start


def bench_compilation_cache() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        cold = _job(root / "cache", root / "cold")
        warm = _job(root / "cache", root / "warm", "seed=1")
        two = _job(root / "cache", root / "two", "seed=[2,3]")
        record = json.loads((root / "warm" / "run_record.json").read_text())
    print(
        f"(b) tiny Ant PPO job through python -m hpo_rs: {cold:.1f} s with an empty "
        f"compilation cache, {warm:.1f} s with the cache filled by a previous job (saves "
        f"{cold - warm:.1f} s per job), {two:.1f} s for two seeds in one job ({two / 2:.1f} s "
        f"per seed); training itself {record['train_wall_s']:.1f} s of the warm job"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=81_920)
    parser.add_argument("--envs", type=int, default=64)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        use_compilation_cache(cache)
        bench_throughput(args.steps, args.envs)
    bench_compilation_cache()


if __name__ == "__main__":
    main()
