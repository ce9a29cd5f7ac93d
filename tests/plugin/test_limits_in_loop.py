"""The loop's own limits in-process: the trial cap it is given, the wall-time check at its
boundary, the one line a reached limit prints, and the clock's readings in the journal."""

from __future__ import annotations

import json

import pytest
from helpers_backend import FunctionBackend, unit_interval_loop
from hydra_plugins.hpo_rs_sweeper._backends import Outcome

LOGGER = "hydra_plugins.hpo_rs_sweeper._loop"


def _loop(tmp_path, clock=None, max_trials=None, **conf):
    backend = FunctionBackend(lambda p, job: Outcome(True, values=(p["x"],)), order_seed=None)
    settings = {"seeds": [1], "n_workers": 2} | conf
    loop = unit_interval_loop(
        tmp_path, backend, max_brackets=2, max_trials=max_trials, clock=clock, **settings
    )
    return loop, backend


def _events(tmp_path):
    return [json.loads(x) for x in (tmp_path / "sweeper_events.jsonl").read_text().splitlines()]


def test_the_trial_cap_given_to_the_loop_wins_over_the_configs(tmp_path):
    loop, _ = _loop(tmp_path, max_trials=3)  # the config's own limit: 2 brackets
    loop.run()
    assert len(loop.state.trials) == 3


@pytest.mark.parametrize(("mode", "word"), [("drain", "draining"), ("cancel", "cancelling")])
def test_a_reached_limit_says_once_whether_it_drains_or_cancels(tmp_path, caplog, mode, word):
    loop, backend = _loop(tmp_path, max_trials=3, on_exhaustion=mode)
    with caplog.at_level("INFO", logger=LOGGER):
        loop.run()
    said = [m for m in caplog.messages if m.startswith("limit reached")]
    assert said == [f"limit reached: no new trials; {word}"]
    assert bool(backend.cancelled) == (mode == "cancel")


def test_the_wall_time_limit_is_reached_at_its_value(tmp_path):
    readings = [1000.0]
    loop, _ = _loop(tmp_path, clock=lambda: readings[0], max_wall_s=50.0)
    loop.state.session_start = 1000.0
    for now, reached in ((1049.999, False), (1050.0, True), (1050.001, True)):
        readings[0] = now
        assert loop._wall_exceeded() is reached
    unlimited, _ = _loop(tmp_path / "other", clock=lambda: 1e9)
    unlimited.state.session_start = 1000.0
    assert unlimited._wall_exceeded() is False


def test_the_header_and_the_last_stop_carry_the_clocks_readings(tmp_path):
    loop, _ = _loop(tmp_path)
    loop.run()
    events = _events(tmp_path)
    assert events[0]["type"] == "header" and events[0]["time"] > 1000.0  # a reading, not 0
    assert events[-1]["type"] == "stop" and events[-1]["time"] > events[-2]["time"] > 1000.0
    assert (tmp_path / "trials.jsonl").read_text().count("\n") == len(loop.state.trials)
