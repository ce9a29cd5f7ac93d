"""A run's retries counted one by one, and the weight seed's canonical form.

Found by `make mutation-check`: an attempt counter set to 1 instead of incremented, and a seed
that let `True` and `1` draw the same weights, passed every test before these.
"""

from __future__ import annotations

import json

from helpers_backend import FunctionBackend, make_conf
from hydra_plugins.hpo_rs_sweeper._backends import Outcome
from hydra_plugins.hpo_rs_sweeper._fidelity import make_schedule
from hydra_plugins.hpo_rs_sweeper._loop import SweepLoop
from hydra_plugins.hpo_rs_sweeper._optimizer import DEHB
from hydra_plugins.hpo_rs_sweeper._search_space import to_configspace
from hydra_plugins.hpo_rs_sweeper._trials import derive_seed


def test_each_retry_is_the_next_attempt_and_drops_its_failed_jobs_id(tmp_path):
    # one worker, one seed: jobs 0 and 1 are trial 0's first two attempts
    def job(p, job_num):
        if job_num < 2:
            return Outcome(False, error=f"boom {job_num}")
        return Outcome(True, values=(p["x"],))

    space = to_configspace({"x": "interval(0.0, 1.0)"}, seed=0)
    opt = DEHB(space, make_schedule(3, None, 3, 1), 0, max_brackets=1)
    backend = FunctionBackend(job, order_seed=None)
    conf = make_conf(n_workers=1, seeds=[1], max_retries=2, max_failure_rate=1.0)
    loop = SweepLoop(opt, backend, conf, tmp_path, lambda o: None)
    loop.run()
    events = [json.loads(x) for x in (tmp_path / "sweeper_events.jsonl").read_text().splitlines()]
    first = [e for e in events if e["type"] == "submit" and e["trial_id"] == 0]
    assert [e["attempt"] for e in first] == [0, 1, 2]
    assert len({e["job_id"] for e in first}) == 3
    trial = json.loads((tmp_path / "trials.jsonl").read_text().splitlines()[0])
    assert trial["retries"] == 2 and trial["status"] == "ok"
    assert trial["errors"] == ["boom 0", "boom 1"]
    assert not set(loop.state.job_to_run) & {e["job_id"] for e in first}


def test_the_weight_seed_ignores_order_and_number_spelling_but_not_type():
    assert derive_seed({"a": 1, "b": "x"}, 7) == derive_seed({"b": "x", "a": 1.0}, 7)
    assert derive_seed({"flag": True}, 7) != derive_seed({"flag": 1}, 7)
    assert derive_seed({"a": 1}, 7) != derive_seed({"a": 1}, 8)
    assert derive_seed({"a": 1}, 7) != derive_seed({"a": 2}, 7)
    assert 0 <= derive_seed({"a": 1}, 7) < 2**32
