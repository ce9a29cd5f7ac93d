"""`reuse_records`: only a finished record of exactly the same resolved config is reused."""

from __future__ import annotations

import dataclasses
import json

from hpo_rs.records import EvaluationSummary, RunRecord
from hpo_rs.run import _finished_record


def test_only_a_finished_record_of_the_same_config_is_reused(tmp_path):
    config = {"seed": 3, "algo": {"learning_rate": 3e-4, "net_arch": (64, 64)}}
    path = tmp_path / "run_record.json"
    assert _finished_record(path, config) is None  # nothing there
    summary = {  # an evaluation summary's fields (typed when read back)
        **{f.name: 0 for f in dataclasses.fields(EvaluationSummary) if f.name != "details"},
        "o_goal": [1.0],
    }
    record = {  # every field a finished record declares (their values do not matter here)
        **{f.name: 0 for f in dataclasses.fields(RunRecord)},
        "status": "ok",
        "config": {"seed": 3, "algo": {"learning_rate": 3e-4, "net_arch": [64, 64]}},
        "selected_checkpoint": {"index": 0, "rule": "best", "fitness": "periodic", **summary},
        "final_evaluation": summary,
        "evaluations": [summary],
    }
    path.write_text(json.dumps(record))
    reused = _finished_record(path, config)  # tuples are lists in JSON
    assert reused is not None and reused.to_json() == record
    incomplete = {k: v for k, v in record.items() if k != "o_goal_mean"}
    path.write_text(json.dumps(incomplete))
    assert _finished_record(path, config) is None  # an older or foreign record: trained again
    path.write_text(json.dumps(record))
    assert _finished_record(path, {**config, "seed": 4}) is None
    path.write_text(json.dumps({**record, "status": "infeasible"}))
    assert _finished_record(path, config) is None
    path.write_text('{"status": "ok", "conf')
    assert _finished_record(path, config) is None
