"""`trials.jsonl` and `incumbent.jsonl` field by field, against the journal that made them.

Each field of a trial line is derived here from the journal's own events (its ask, submits,
results and tell), so a field written from the wrong source, or not at all, fails.
"""

from __future__ import annotations

import json

import pytest
from helpers_backend import FunctionBackend, make_conf
from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._loop import SweepLoop
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace


def _lines(path):
    return [json.loads(x) for x in path.read_text().splitlines()]


def _sweep(tmp_path, seed_mode="per_seed", crash_after_polls=None, incumbent="full_budget"):
    def job(p, job_num):  # even jobs write inside the sweep dir, odd ones elsewhere
        where = tmp_path / f"jobs/{job_num}" if job_num % 2 == 0 else f"/elsewhere/{job_num}"
        return Outcome(True, values=(p["x"] + p["budget"],), job_dir=str(where))

    space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=0)
    opt = DEHB(space, make_schedule(9, None, 3, 1), 0, max_brackets=2)
    backend = FunctionBackend(job, order_seed=3, crash_after_polls=crash_after_polls)
    conf = make_conf(seeds=[1, 2], seed_mode=seed_mode, n_workers=2, incumbent=incumbent)
    return SweepLoop(opt, backend, conf, tmp_path, lambda o: None)


@pytest.mark.parametrize("seed_mode", ["per_seed", "all"])
def test_each_trial_line_is_what_the_journal_says_of_that_trial(tmp_path, seed_mode):
    _sweep(tmp_path, seed_mode).run()
    events = _lines(tmp_path / "sweeper_events.jsonl")
    trials = _lines(tmp_path / "trials.jsonl")
    assert len(trials) == len([e for e in events if e["type"] == "tell"]) > 5
    for line in trials:
        mine = [
            e
            for e in events
            if line["trial_id"] in (e.get("trial_id"), e.get("trial", {}).get("trial_id"))
        ]
        ask = next(e for e in mine if e["type"] == "ask")
        tell = next(e for e in mine if e["type"] == "tell")
        submits = {e["run"]: e for e in mine if e["type"] == "submit"}
        results = {e["run"]: e for e in mine if e["type"] == "result"}
        runs = sorted(submits)
        assert {k: line[k] for k in ("config", "bracket", "rung", "budget", "origin")} == {
            k: ask["trial"][k] for k in ("config", "bracket", "rung", "budget", "origin")
        }
        assert line["seeds"] == ([[1, 2]] if seed_mode == "all" else [1, 2])
        assert line["overrides"] == ask["overrides"]
        assert line["asked_at"] == ask["time"] and line["told_at"] == tell["time"]
        assert line["job_ids"] == [submits[r]["job_id"] for r in runs]
        assert line["job_nums"] == [submits[r]["job_num"] for r in runs]
        dirs = [results[r]["job_dir"] for r in runs]
        assert line["job_dirs"] == [
            d.removeprefix(f"{tmp_path}/") if d.startswith(str(tmp_path)) else d for d in dirs
        ]
        assert any(d.startswith("jobs/") for t in trials for d in t["job_dirs"])


def test_the_incumbent_lines_appended_live_survive_a_crash(tmp_path):
    loop = _sweep(tmp_path, crash_after_polls=20, incumbent="any_fidelity")
    with pytest.raises(KeyboardInterrupt):
        loop.run()
    trials = _lines(tmp_path / "trials.jsonl")  # as appended: no final rewrite after a crash
    incumbents = _lines(tmp_path / "incumbent.jsonl")
    assert incumbents == [json.loads(json.dumps(vars(i))) for i in loop.state.incumbents]
    assert len(incumbents) >= 2  # the crash came after two of them
    for line in incumbents:
        position = next(i for i, t in enumerate(trials) if t["trial_id"] == line["trial_id"])
        trial = trials[position]
        assert line["n_trials"] == position + 1  # a new best is the trial just told
        assert line["cumulative_cost"] == sum(t["cost"] for t in trials[: position + 1])
        assert (line["config"], line["budget"], line["fitness"], line["value"]) == (
            trial["config"],
            trial["budget"],
            trial["fitness"],
            trial["value"],
        )


@pytest.mark.parametrize("failed_value", ["worst", "123.0"])
def test_an_old_journals_non_finite_tell_replays_as_a_failure_told_the_failure_value(
    tmp_path, caplog, failed_value
):
    def loop():
        space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=0)
        opt = DEHB(space, make_schedule(9, None, 3, 1), 0, max_brackets=1)
        backend = FunctionBackend(lambda p, j: Outcome(True, values=(p["x"],)), order_seed=None)
        conf = make_conf(seeds=[1], n_workers=1, failed_value=failed_value)
        return SweepLoop(opt, backend, conf, tmp_path, lambda o: None)

    loop().run()
    journal = tmp_path / "sweeper_events.jsonl"
    lines = [json.loads(x) for x in journal.read_text().splitlines()]
    tells = [i for i, e in enumerate(lines) if e["type"] == "tell"]
    told = lines[tells[3]]
    told["value"] = float("nan")  # as an older version journaled an overflowed mean
    # the journal ends at that tell (later asks would differ once it replays as a failure)
    journal.write_text("".join(json.dumps(e) + "\n" for e in lines[: tells[3] + 1]))
    worst = max(lines[i]["value"] for i in tells[:3])  # the worst ok value before it
    resumed = loop()
    with caplog.at_level("WARNING", logger="hydra_plugins.hpo_rs_sweeper._state"):
        resumed.replay()
    trial = next(t for t in resumed.state.trials if t.trial_id == told["trial_id"])
    expected = worst if failed_value == "worst" else 123.0
    assert (trial.status, trial.value, trial.fitness) == ("failed", expected, expected)
    assert caplog.messages == [
        f"the journal tells trial {told['trial_id']} the non-finite value nan (journaled by an "
        f"older version); replayed as a failed trial with the value {expected} "
        "(hydra.sweeper.failure.failed_value)"
    ]


def test_a_fresh_sweep_starts_its_line_files_empty(tmp_path):
    (tmp_path / "trials.jsonl").write_text('{"stale": "line of another sweep"}\n')
    loop = _sweep(tmp_path, crash_after_polls=6)
    with pytest.raises(KeyboardInterrupt):
        loop.run()
    trials = _lines(tmp_path / "trials.jsonl")  # as appended before the crash
    assert trials and all("stale" not in t for t in trials)
