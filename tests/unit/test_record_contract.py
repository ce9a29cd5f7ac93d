"""The run record's one declaration (`hpo_rs.records.RunRecord`) against what analysis reads.

`analysis` imports nothing of `hpo_rs` (the packages stay apart), so this test is where the
two meet: a tidy row is built from a record holding exactly RunRecord's fields.
"""

from __future__ import annotations

import dataclasses

import pytest

from analysis.campaign_io import _tidy_row
from analysis.schema import CELL_KEYS, InputTableError
from hpo_rs.records import EvaluationSummary, RunRecord

FIELDS = [f.name for f in dataclasses.fields(RunRecord)]
SUMMARY_FIELDS = [f.name for f in dataclasses.fields(EvaluationSummary) if f.name != "details"]


def _record() -> dict:
    values = {name: float(i) for i, name in enumerate(FIELDS)}
    return {**values, "config": {}, "policy": None, "git_revision": None}


def test_a_tidy_row_reads_only_fields_the_run_record_declares(tmp_path):
    entry = {**{key: "x" for key in (*CELL_KEYS, "optimisation_seed")}, "evaluation_seed": 7}
    record = _record()
    row = _tidy_row(entry, record, tmp_path)
    for column, field in [
        ("o_goal_mean", "o_goal_mean"),
        ("o_goal_std", "o_goal_std"),
        ("default_return_mean", "default_return_mean"),
        ("default_return_std", "default_return_std"),
        ("budget", "budget_steps"),
        ("n_episodes", "n_episodes"),
        ("env_steps", "env_steps"),
        ("wall_s", "wall_s"),
        ("direction", "direction"),
    ]:
        assert row[column] == record[field], column
        # and the row needs it: a record without it is refused, naming the field
        with pytest.raises(InputTableError, match=f"missing field '{field}'"):
            _tidy_row(entry, {k: v for k, v in record.items() if k != field}, tmp_path)


def test_an_infeasible_record_is_typed_and_never_read_as_a_finished_one(tmp_path, caplog):
    import json

    from analysis.campaign_io import read_campaign
    from hpo_rs.records import build_infeasible_record, write_record

    record = build_infeasible_record({"seed": 3}, "too small to wipe", ["seed=3"])
    data = record.to_json()
    assert data["status"] == "infeasible" and data["reason"] == "too small to wipe"
    assert data["config"] == {"seed": 3} and data["versions"]["numpy"]
    with pytest.raises(ValueError, match="not a finished run record"):
        RunRecord.from_json(data)
    # a campaign folder holding it: analysis counts it refused, and the table stays empty
    job = tmp_path / "job"
    job.mkdir()
    entry = {**{key: "x" for key in CELL_KEYS}, "optimisation_seed": 1, "evaluation_seed": 7}
    (job / "campaign_entry.json").write_text(json.dumps({**entry, "kind": "training"}))
    write_record(job / "run_record.json", data)
    with caplog.at_level("INFO", logger="analysis.io"):
        assert read_campaign(tmp_path, allow_empty=True).empty
    assert "0 finished trainings, 0 without a record, 1 refused" in caplog.text


def test_an_evaluation_summary_reads_back_typed_with_the_envs_own_details():
    from hpo_rs.records import SelectedCheckpoint

    written = {
        "env_steps": 500,
        "objective_value": 0.5,
        "o_goal_mean": 0.5,
        "o_goal_std": 0.5,
        "default_return_mean": 2.0,
        "default_return_std": 1.0,
        "n_episodes": 2,
        "o_goal": [0.0, 1.0],
        "default_return": [1.0, 3.0],
        "length": [10, 20],
        "task_complete_mean": 0.5,  # the env's own per-episode value and its mean
        "task_complete": [0.0, 1.0],
        "direction": "maximize",
    }
    summary = EvaluationSummary.from_json(written)
    assert summary.details == {"task_complete": [0.0, 1.0]} and summary.length == [10, 20]
    assert summary.to_json() == written and list(summary.to_json()) == list(written)
    chosen = {"index": 1, "rule": "best", "fitness": "periodic", **written}
    selected = SelectedCheckpoint.from_json(chosen)
    assert (selected.index, selected.details) == (1, summary.details)
    assert selected.to_json() == chosen and list(selected.to_json()) == list(chosen)
    with pytest.raises(ValueError, match="without `length`"):
        EvaluationSummary.from_json({k: v for k, v in written.items() if k != "length"})


def test_a_record_with_an_unreadable_evaluation_is_not_a_finished_one():
    record = {**_record(), "status": "ok"}  # every field a number
    with pytest.raises(ValueError, match="not a finished run record: an evaluation summary is"):
        RunRecord.from_json(record)
    summary = {**{name: 0 for name in SUMMARY_FIELDS}, "task_complete": [1.0]}
    record |= {"selected_checkpoint": {"index": 0, "rule": "best", "fitness": "periodic"}}
    record |= {"final_evaluation": summary, "evaluations": [summary]}
    with pytest.raises(ValueError, match=r"not a finished run record: .*without `env_steps`"):
        RunRecord.from_json(record)  # the selected checkpoint has no evaluation
    record["selected_checkpoint"] |= summary
    assert RunRecord.from_json(record).final_evaluation.details == {"task_complete": [1.0]}


def test_a_record_written_before_an_added_field_reads_back_without_it_and_no_other():
    summary = {**{name: 0 for name in SUMMARY_FIELDS}}
    record = {**_record(), "status": "ok", "final_evaluation": summary, "evaluations": [summary]}
    record["selected_checkpoint"] = {"index": 0, "rule": "best", "fitness": "periodic", **summary}
    assert RunRecord.from_json(record).compile_wall_s == FIELDS.index("compile_wall_s")
    del record["compile_wall_s"]  # a record of before the rejax trainer
    assert RunRecord.from_json(record).compile_wall_s is None
    del record["eval_wall_s"]  # a field of schema 1 itself stays required
    with pytest.raises(ValueError, match="not a finished run record: no `eval_wall_s`"):
        RunRecord.from_json(record)
