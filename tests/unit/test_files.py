"""The atomic writers of hpo-rs and of the analysis: strict JSON, the umask's mode, no torn file."""

from __future__ import annotations

import json
import math
import os
import stat

import pytest

from analysis.files import write_atomic as write_analysis_file
from hpo_rs.files import atomic_path
from hpo_rs.records import write_record


def _strict(text: str):
    def refuse(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def group_umask():
    previous = os.umask(0o022)
    yield
    os.umask(previous)


def test_a_record_with_a_non_finite_number_is_strict_json_saying_where(tmp_path):
    record = {"evaluations": [{"return": 1.5}, {"return": math.nan}], "objective": -math.inf}
    write_record(tmp_path / "run_record.json", record)
    written = _strict((tmp_path / "run_record.json").read_text())
    assert written["evaluations"] == [{"return": 1.5}, {"return": None}]
    assert written["objective"] is None
    assert written["non_finite"] == ["evaluations[1].return", "objective"]
    write_record(tmp_path / "clean.json", {"a": 1.0})
    assert "non_finite" not in _strict((tmp_path / "clean.json").read_text())


@pytest.mark.usefixtures("group_umask")
def test_records_policies_and_tables_are_readable_by_the_group(tmp_path):
    write_record(tmp_path / "run_record.json", {"a": 1})
    with atomic_path(tmp_path / "policy.zip", suffix=".zip") as tmp:
        tmp.write_bytes(b"PK")  # as SB3's save writes its own file at the path it is given
    write_analysis_file(tmp_path / "tables" / "task_performance.csv", "a,b\n")
    for name in ("run_record.json", "policy.zip", "tables/task_performance.csv"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.zip", "run_record.json", "tables"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    (tmp_path / "policy.zip").write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "policy.zip") as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("the writer died")
    assert (tmp_path / "policy.zip").read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["policy.zip"]


def test_every_package_names_the_record_file_as_hpo_rs_writes_it():
    # the three packages import nothing of each other: each has one constant, tied here
    from analysis.io import RECORD_NAME as read_by_analysis
    from hpo_rs.policies import POLICY_NAME
    from hpo_rs.records import RECORD_NAME
    from launchers import campaign_plan, landscape

    assert read_by_analysis == campaign_plan.RECORD == landscape.RECORD == RECORD_NAME
    assert POLICY_NAME == "policy.zip"  # the name the record's `policy.file` carries
