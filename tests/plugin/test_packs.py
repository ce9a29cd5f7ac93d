"""Packed jobs (`hydra.sweeper.pack`): several trials' runs in one job, each its own outcome.

In-process through `FunctionBackend` (helpers_backend.py) for the loop's rules; with real
processes (submitit_local, the tiny app's pack function) for the job itself, determinism,
and kill -9 then resume.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
from helpers_backend import FunctionBackend, StepClock, make_conf
from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._loop import SweepLoop
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._plan import plan
from hydra_plugins.hpo_rs_sweeper._search_space import SearchSpaceError, to_configspace
from test_sweeps import APP, _kill_when, _sweep, _trials

PACKED = ("hydra.sweeper.pack.size=3", "hydra.sweeper.pack.function=app:train_pack")


def _events(sweep_dir: Path) -> list[dict]:
    lines = (sweep_dir / "sweeper_events.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines if line.endswith("}")]


def _packs(events: list[dict]) -> dict[str, list[dict]]:
    """Every packed job of a journal: its id -> its members' submit events."""
    packs: dict[str, list[dict]] = {}
    for e in events:
        if e["type"] == "submit" and "pack" in e:
            packs.setdefault(e["pack"], []).append(e)
    return packs


def _width_loop(tmp_path, backend, **conf) -> SweepLoop:
    """DEHB over x and a network `width` (static: what changes a program), budgets 1/3/9."""
    space = to_configspace({"x": "interval(0.0, 1.0)", "width": "choice(16, 32)"}, seed=0)
    opt = DEHB(space, make_schedule(9, None, 3, 1), 0, max_brackets=2)
    options = dict(pack_size=3, pack_function="app:train_pack", pack_static=["width"])
    return SweepLoop(
        opt,
        backend,
        make_conf(**(options | conf)),
        tmp_path,
        lambda o: None,
        header={"algorithm": "dehb"},
        clock=StepClock(),
    )


def _ok(p, job):
    return Outcome(True, values=(p["x"] + 0.01 * p["seed"],))


def test_a_pack_holds_up_to_size_trials_of_one_budget_and_static_value_and_fills_a_worker(
    tmp_path,
):
    backend = FunctionBackend(_ok, order_seed=3, max_per_poll=2)
    loop = _width_loop(tmp_path, backend, n_workers=2)
    loop.run()
    events = _events(tmp_path)
    asks = {e["trial"]["trial_id"]: e["trial"] for e in events if e["type"] == "ask"}
    packs = _packs(events)
    assert packs and all(e["type"] != "submit" or "pack" in e for e in events)
    for members in packs.values():
        trials = {m["trial_id"] for m in members}
        assert len(trials) <= 3
        assert len({asks[t]["budget"] for t in trials}) == 1
        assert len({asks[t]["config"]["width"] for t in trials}) == 1
        # every seed of a trial in its pack (2 seeds): a trial is never split over jobs
        assert sorted(m["run"] for m in members) == sorted([0, 1] * len(trials))
    assert max(len({m["trial_id"] for m in ms}) for ms in packs.values()) == 3  # packs fill
    # a worker is a job: at most 2 packs in flight, however many runs they hold
    in_flight, most = set(), 0
    run_pack = {}
    for e in events:
        if e["type"] == "submit":
            run_pack[(e["trial_id"], e["run"])] = e["pack"]
            in_flight.add(e["pack"])
            most = max(most, len(in_flight))
        elif e["type"] == "result":
            pack = run_pack.pop((e["trial_id"], e["run"]))
            if pack not in run_pack.values():
                in_flight.discard(pack)
    assert most == 2
    # every trial told once, each of its runs with one result
    tells = [e["trial_id"] for e in events if e["type"] == "tell"]
    assert sorted(tells) == sorted(asks)
    assert len(loop.state.trials) == len(asks)


def test_a_member_that_fails_fails_alone_and_is_retried_in_a_later_pack(tmp_path):
    failing = lambda p, job: Outcome(False, error="nan member") if job == 1 else _ok(p, job)  # noqa: E731
    loop = _width_loop(tmp_path, FunctionBackend(failing, order_seed=None), n_workers=1)
    loop.run()
    events = _events(tmp_path)
    (retry,) = [e for e in events if e["type"] == "reserve" and e.get("run") is not None]
    assert "nan member" in retry["error"]
    first_pack = next(iter(_packs(events).values()))
    others = [(m["trial_id"], m["run"]) for m in first_pack if m["job_num"] != 1]
    results = {(e["trial_id"], e["run"]): e for e in events if e["type"] == "result"}
    assert all(results[key]["ok"] for key in others)  # its pack's other members: unharmed
    resubmit = [
        e
        for e in events
        if e["type"] == "submit" and (e["trial_id"], e["run"]) == (retry["trial_id"], retry["run"])
    ]
    assert len(resubmit) == 2 and resubmit[1]["pack"] != resubmit[0]["pack"]
    assert all(t.status == "ok" for t in loop.state.trials)


def test_without_packing_the_journal_is_as_before(tmp_path):
    loop = _width_loop(tmp_path, FunctionBackend(_ok), pack_size=1, pack_function=None)
    loop.run()
    submits = [e for e in _events(tmp_path) if e["type"] == "submit"]
    assert submits and not any("pack" in e for e in submits)
    assert len({e["job_id"] for e in submits}) == len(submits)


def test_packing_is_refused_without_a_pack_function_or_with_an_unknown_static_key():
    with pytest.raises(ValueError, match=r"pack.function.*module:function"):
        make_conf(pack_size=2)
    conf = make_conf(pack_size=2, pack_function="app:train_pack", pack_static=["widht"])
    conf.params = {"x": "interval(0.0, 1.0)", "width": "choice(16, 32)"}
    with pytest.raises(SearchSpaceError, match=r"\['widht'\].*its parameters: width, x"):
        plan("dehb", conf, [])


def _packed_sweep(sweep_dir: Path, *overrides: str, wait: bool = True):
    """The app's sweep, packed, its pack function importable by the jobs."""
    env = {"PYTHONPATH": str(APP.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    common = ("hydra/launcher=submitit_local", "hydra.sweeper.limits.brackets=1", *PACKED)
    return _sweep(sweep_dir, *common, *overrides, wait=wait, env=env)


@pytest.mark.slow
def test_a_packed_sweep_runs_members_in_one_process_each_in_its_folder_and_repeats_exactly(
    tmp_path,
):
    # one worker: told in one order, so repeatable; 7 trials: packs of 3, 3 and 1 (+ a retry)
    one = ("nan_jobs=[1]", "hydra.sweeper.n_workers=1", "hydra.sweeper.limits.n_trials=7")
    runs = [_packed_sweep(tmp_path / name, *one) for name in "ab"]
    for out in runs:
        assert out.returncode == 0, out.stderr[-3000:]
    first, second = (_trials(tmp_path / name) for name in "ab")
    key = lambda ts: [(t["config"], t["budget"], t["value"], t["status"]) for t in ts]  # noqa: E731
    assert key(first) == key(second)
    # members of one pack ran in one process, each into its own job folder
    packs = _packs(_events(tmp_path / "a"))
    assert len(packs) < sum(len(m) for m in packs.values())
    pids = [
        {(tmp_path / "a" / str(m["job_num"]) / "packed.txt").read_text() for m in members}
        for members in packs.values()
    ]
    assert all(len(p) == 1 for p in pids) and len(set.union(*pids)) == len(packs)
    # job 1 returned NaN: that member failed alone, was retried and the trial finished ok
    assert all(t["status"] == "ok" for t in first)
    assert [t["retries"] for t in first].count(1) == 1
    assert "packed" in runs[0].stdout + runs[0].stderr


def test_a_batch_launcher_runs_a_pack_in_the_drivers_process(tmp_path):
    env = {"PYTHONPATH": str(APP.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = _sweep(
        tmp_path / "s",
        "hydra/launcher=basic",
        "hydra.sweeper.limits.n_trials=4",
        *PACKED,
        env=env,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    trials = _trials(tmp_path / "s")
    assert len(trials) == 4 and all(t["status"] == "ok" for t in trials)
    packs = _packs(_events(tmp_path / "s"))
    assert [len(m) for m in packs.values()] == [6, 2]  # 3 trials x 2 seeds, then 1 x 2
    pids = {p.read_text() for p in (tmp_path / "s").glob("*/packed.txt")}
    assert len(pids) == 1  # all in the driver's process


def test_a_pack_function_that_cannot_be_imported_is_refused_before_any_job(tmp_path):
    out = _sweep(
        tmp_path / "s",
        "hydra/launcher=submitit_local",
        "hydra.sweeper.pack.size=2",
        "hydra.sweeper.pack.function=app:no_such_function",
    )
    assert out.returncode != 0
    assert "hydra.sweeper.pack.function" in out.stderr and "no_such_function" in out.stderr
    assert not (tmp_path / "s" / "0").exists()


@pytest.mark.slow
def test_kill_minus_nine_mid_pack_then_resume_reattaches_or_reruns_each_pack_whole(tmp_path):
    slow = ("hydra.sweeper.n_workers=1", "sleep_per_budget=0.03", "hydra.sweeper.limits.n_trials=6")
    reference = _packed_sweep(tmp_path / "ref", *slow)
    assert reference.returncode == 0, reference.stderr[-2000:]
    events = tmp_path / "s" / "sweeper_events.jsonl"
    _kill_when(
        _packed_sweep(tmp_path / "s", *slow, wait=False),
        # the second pack submitted (6 members a pack: 3 trials x 2 seeds), the first told
        lambda: events.exists() and events.read_text().count('"pack"') >= 12,
    )
    before = _events(tmp_path / "s")
    finished = {(e["trial_id"], e["run"]) for e in before if e["type"] == "result"}
    in_flight = [
        e for e in before if e["type"] == "submit" and (e["trial_id"], e["run"]) not in finished
    ]
    assert in_flight and all("pack" in e for e in in_flight), "the kill found no pack in flight"
    resumed = _packed_sweep(tmp_path / "s", *slow, "hydra.sweeper.resume=true")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    same = lambda ts: [(t["config"], t["budget"], t["value"]) for t in ts]  # noqa: E731
    assert same(_trials(tmp_path / "s")) == same(_trials(tmp_path / "ref"))
    after = _events(tmp_path / "s")[len(before) :]
    said = re.findall(
        r"job (\S+) \(trial \d+, seed \d+\), in flight when the last driver "
        r"ended: (re-attached|run again)",
        resumed.stdout,
    )
    assert sorted(job for job, _ in said) == sorted(e["job_id"] for e in in_flight)
    # a pack run again goes out whole, as one pack again: the same members in one job
    rerun = {e["job_id"] for e in in_flight} & {job for job, word in said if word == "run again"}
    if rerun:
        runs = {(e["trial_id"], e["run"]) for e in in_flight if e["job_id"] in rerun}
        again = [e for e in after if e["type"] == "submit" and (e["trial_id"], e["run"]) in runs]
        assert len(again) == len(runs) and len({e["pack"] for e in again}) == 1
