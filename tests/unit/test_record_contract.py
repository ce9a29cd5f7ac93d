"""The run record's one declaration (`hpo_rs.records.RunRecord`) against what analysis reads.

`analysis` imports nothing of `hpo_rs` (the packages stay apart), so this test is where the
two meet: a tidy row is built from a record holding exactly RunRecord's fields.
"""

from __future__ import annotations

import dataclasses

import pytest

from analysis.campaign_io import _tidy_row
from analysis.schema import CELL_KEYS, InputTableError
from hpo_rs.records import RunRecord

FIELDS = [f.name for f in dataclasses.fields(RunRecord)]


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
