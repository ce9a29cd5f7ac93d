"""A resume's header check in-process: which settings must match the journal, and what is said.

`test_sweeps.py` resumes real sweeps with changed settings in job processes; these tests apply
a journal's header to a `SweepState` directly, one setting at a time.
"""

from __future__ import annotations

import re

import pytest
from hydra_plugins.hpo_rs_sweeper._events import Header
from hydra_plugins.hpo_rs_sweeper._state import ResumeMismatch, SweepState
from hydra_plugins.hpo_rs_sweeper.config import typed_conf
from omegaconf import OmegaConf

HEADER = {
    "algorithm": "dehb",
    "fixed_overrides": ["a=1", "b=2"],
    "space": {"x": "interval(0.0, 1.0)"},
    "seeds": [1, 2],
    "direction": "minimize",
}


def _state(tmp_path, header):
    conf = typed_conf("dehb", OmegaConf.create({"fidelity": {"max": 9}, "limits": {"brackets": 1}}))
    return SweepState(None, tmp_path, conf, header=header)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("key", "now"),
    [
        ("algorithm", "random"),
        ("space", {"x": "interval(0.0, 2.0)"}),
        ("seeds", [1, 3]),
        ("direction", "maximize"),
        ("fixed_overrides", ["a=1", "b=3"]),
    ],
)
def test_a_resume_with_one_setting_changed_is_refused_naming_it_and_both_values(tmp_path, key, now):
    state = _state(tmp_path, HEADER | {key: now})
    expected = (
        f"resume refused: `{key}` was {HEADER[key]!r} in the journal of {tmp_path}, now "
        f"{now!r}. A resume continues the same sweep (only limits may change); start a new "
        "hydra.sweep.dir for different settings"
    )
    with pytest.raises(ResumeMismatch, match=f"^{re.escape(expected)}$"):
        state.apply(Header(sweep=HEADER))


def test_a_setting_only_one_side_has_is_a_difference(tmp_path):
    with pytest.raises(ResumeMismatch, match=r"`warm_start` was None in the journal"):
        _state(tmp_path, HEADER | {"warm_start": [{"x": 0.5}]}).apply(Header(sweep=HEADER))
    with pytest.raises(ResumeMismatch, match=r"`direction` was 'minimize' .*, now None\."):
        _state(tmp_path, {k: v for k, v in HEADER.items() if k != "direction"}).apply(
            Header(sweep=HEADER)
        )


def test_the_first_differing_setting_in_name_order_is_named(tmp_path):
    state = _state(tmp_path, HEADER | {"seeds": [9], "algorithm": "random"})
    with pytest.raises(ResumeMismatch, match=r"^resume refused: `algorithm`"):
        state.apply(Header(sweep=HEADER))


def test_fixed_overrides_in_another_order_are_the_same_sweep(tmp_path):
    state = _state(tmp_path, HEADER | {"fixed_overrides": ["b=2", "a=1"]})
    state.apply(Header(sweep=HEADER))
    assert state.logged_header == HEADER


def test_with_both_task_configs_the_config_decides_what_the_overrides_mean(tmp_path):
    logged = HEADER | {"task_config": {"a": 1, "b": 2}}
    # one override dropped because it equals the default: the composed config is the same
    state = _state(tmp_path, logged | {"fixed_overrides": ["a=1"]})
    state.apply(Header(sweep=logged))
    assert state.changed_task_config() is None
    assert not state.header_due
    # only one side holds a task config: the overrides themselves must match
    with pytest.raises(ResumeMismatch, match=r"`fixed_overrides` was \['a=1', 'b=2'\]"):
        _state(tmp_path, HEADER | {"fixed_overrides": ["a=1"]}).apply(Header(sweep=logged))


def test_a_changed_task_config_names_its_first_leaf_and_counts_the_rest(tmp_path):
    logged = HEADER | {"task_config": {"env": {"w": 1.0, "v": 2}, "maximize": False, "n": 3}}
    now = HEADER | {"task_config": {"env": {"w": 0.5, "v": 2, "u": 1}, "maximize": True, "n": 3}}
    state = _state(tmp_path, now)
    state.apply(Header(sweep=logged))
    assert state.changed_task_config() == (
        "`env.u` was '<absent>' when the sweep started, now 1 (and 2 more)"
    )
    assert state.header_due  # the new config is journaled before the sweep goes on
    one = _state(tmp_path, logged | {"task_config": {"n": 4}})
    one.apply(Header(sweep=logged | {"task_config": {"n": 3}}))
    assert one.changed_task_config() == "`n` was 3 when the sweep started, now 4"
    whole = _state(tmp_path, logged | {"task_config": 5})
    whole.apply(Header(sweep=logged | {"task_config": 4}))
    assert whole.changed_task_config() == "`<the whole config>` was 4 when the sweep started, now 5"


def test_no_header_to_check_is_not_a_mismatch(tmp_path):
    state = _state(tmp_path, None)
    state.apply(Header(sweep=HEADER))
    assert state.logged_header == HEADER and state.changed_task_config() is None
    assert not state.header_due
    assert _state(tmp_path, HEADER).header_due  # a new sweep journals its header first


def _loop(tmp_path, task_config, **conf):
    from helpers_backend import FunctionBackend, make_conf
    from hydra_plugins.hpo_rs_sweeper._backends import Outcome
    from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
    from hydra_plugins.hpo_rs_sweeper._loop import SweepLoop
    from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
    from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace

    space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=0)
    opt = DEHB(space, make_schedule(3, None, 3, 1), 0, max_brackets=1)
    backend = FunctionBackend(lambda p, job: Outcome(True, values=(p["x"],)), order_seed=None)
    header = HEADER | {"task_config": task_config}
    return SweepLoop(
        opt, backend, make_conf(seeds=[1], **conf), tmp_path, lambda o: None, header=header
    )


def test_a_resume_refuses_a_changed_task_config_unless_told_to_accept_it(tmp_path, caplog):
    _loop(tmp_path, {"maximize": False}).run()
    with pytest.raises(
        ResumeMismatch,
        match=(
            r"^resume refused: the task's config changed since the sweep in .* started: "
            r"`maximize` was False when the sweep started, now True; its trials would optimise two "
            r"tasks\. Undo the change, .*accept_changed_config=true to continue with it knowingly$"
        ),
    ):
        _loop(tmp_path, {"maximize": True}).replay()
    accepted = _loop(tmp_path, {"maximize": True}, accept_changed_config=True)
    with caplog.at_level("WARNING"):
        accepted.replay()
    assert caplog.messages == [
        "continuing with a changed task config (accepted): `maximize` was False when the sweep "
        "started, now True"
    ]
    assert len(accepted.state.trials) == 4


def test_a_replay_given_the_events_applies_those_not_the_files(tmp_path):
    from hydra_plugins.hpo_rs_sweeper._events import Journal

    _loop(tmp_path, {"n": 1}).run()
    events = Journal(tmp_path / "sweeper_events.jsonl").read(repair=True)
    tells = [i for i, e in enumerate(events) if e.kind == "tell"]
    resumed = _loop(tmp_path, {"n": 1})
    resumed.replay(events[: tells[1] + 1])  # the journal as the caller read it: two tells
    assert len(resumed.state.trials) == 2


def test_a_task_config_change_is_judged_only_where_both_sides_hold_one(tmp_path):
    for logged, now in (
        (HEADER, HEADER | {"task_config": {"n": 1}}),
        (HEADER | {"task_config": {"n": 1}}, HEADER),
    ):
        state = _state(tmp_path, now)
        state.apply(Header(sweep=logged | {"fixed_overrides": now["fixed_overrides"]}))
        assert state.changed_task_config() is None


@pytest.mark.parametrize(
    ("was", "now", "said"),
    [
        (
            {"a": 1, "b": 2},
            {"a": 3, "b": 4},
            "`a` was 1 when the sweep started, now 3 (and 1 more)",
        ),
        (
            {"env": {"w": 1, "v": 2}},
            {"env": {"w": 1}},
            "`env.v` was 2 when the sweep started, now '<absent>'",
        ),
        ({"env": {"w": 1}}, {"env": 3}, "`env` was {'w': 1} when the sweep started, now 3"),
        ({"env": 3}, {"env": {"w": 1}}, "`env` was 3 when the sweep started, now {'w': 1}"),
    ],
)
def test_a_changed_task_config_is_told_leaf_by_leaf(tmp_path, was, now, said):
    state = _state(tmp_path, HEADER | {"task_config": now})
    state.apply(Header(sweep=HEADER | {"task_config": was}))
    assert state.changed_task_config() == said


def test_a_resume_says_what_it_found(tmp_path, caplog):
    _loop(tmp_path, {"n": 1}).run()
    resumed = _loop(tmp_path, {"n": 1})
    with caplog.at_level("INFO", logger="hydra_plugins.hpo_rs_sweeper._loop"):
        resumed.replay()
    assert f"resumed {tmp_path}: 4 trials finished, 0 pending, next job #4" in caplog.messages
