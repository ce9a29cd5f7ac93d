"""`make mutation-check` on one small module: a real mutmut run, in a copy, after a baseline.

What the tool promises: the working tree is never edited, a baseline that fails stops the run
before any mutant (a failing test would make its mutants look killed), and the report gives
the module's score from mutmut's own verdicts.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tests" / "mutation_check.py"
MODULE = "launchers/hydra_plugins/hpo_rs_sweeper/_kinds.py"

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("git") is None, reason="the copy lists the tree with git"),
]


def _digest() -> str:
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached"],  # tracked: other suites may write beside
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    digest = hashlib.sha256()
    for name in sorted(n for n in listed.split("\0") if n and (ROOT / n).is_file()):
        digest.update(name.encode() + (ROOT / name).read_bytes())
    return digest.hexdigest()


def _run(tmp_path, tests):
    return subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            "--modules",
            MODULE,
            "--tests",
            *tests,
            "--copy",
            str(tmp_path / "copy"),
            "--max-children",
            "1",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_a_module_is_mutated_in_a_copy_and_scored_from_mutmuts_verdicts(tmp_path):
    before = _digest()
    kinds = [
        "test_the_kind_shares_match_recent_successes",
        "test_a_dehb_tell_into_a_full_slot_records_whether_its_kind_won",
        "test_a_trial_counts_for_the_kind_it_was",
    ]
    result = _run(tmp_path, [f"tests/plugin/test_units.py::{name}" for name in kinds])
    assert _digest() == before  # the working tree is as it was
    out = result.stdout
    assert "baseline: the selected tests, unmutated, in the copy" in out
    row = next(line for line in out.splitlines() if line.startswith(f"| `{MODULE}` |"))
    mutants, killed, timeout, survived, no_tests, not_run, score = (
        cell.strip() for cell in row.split("|")[2:9]
    )
    assert int(mutants) > 20 and int(not_run) == 0
    caught = int(killed) + int(timeout)
    assert caught + int(survived) + int(no_tests) == int(mutants)
    assert score == f"{100 * caught / int(mutants):.1f} %"
    assert result.returncode == (0 if caught / int(mutants) >= 0.9 else 1), out[-2000:]
    report = (tmp_path / "copy" / "mutation_report.md").read_text()
    assert report.count("### ") == int(survived) + int(no_tests)


def test_a_failing_baseline_stops_the_run_before_any_mutant(tmp_path):
    failing = tmp_path / "test_fails.py"
    failing.write_text("def test_fails():\n    assert False\n")
    copy_tests = "tests/plugin/test_units.py::test_a_trial_counts_for_the_kind_it_was"
    result = _run(tmp_path, [copy_tests, str(failing)])
    assert result.returncode != 0
    assert "baseline failed (pytest exit 1): fix the tests first" in result.stdout + result.stderr
    assert not (tmp_path / "copy" / "mutants" / "mutmut-stats.json").exists()
