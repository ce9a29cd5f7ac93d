"""`make published-data`, offline: the pinned files from a file:// copy, checked byte for byte."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from helpers_tidy import run_analysis

from analysis import published
from analysis.io import read_evaluations

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT.parent / "shared" / "reference"

pytestmark = pytest.mark.skipif(
    not REFERENCE.is_dir(), reason="the published data are not beside this clone (../shared)"
)


def test_the_published_files_arrive_verified_and_feed_the_tables(tmp_path):
    out = tmp_path / "published"
    done = subprocess.run(
        ["make", "published-data", f"PUBLISHED={out}", f"PUBLISHED_URL=file://{REFERENCE}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*.csv")) == sorted(published.FILES)
    assert len(read_evaluations(out)) == 2670


def test_a_file_that_is_not_the_published_one_is_refused_and_not_written(tmp_path):
    source = tmp_path / "mirror"
    shutil.copytree(REFERENCE, source)
    name = "optimisation_experiments/optimisation_incumbent_data.csv"
    with (source / name).open("a") as handle:
        handle.write("tampered\n")
    out = tmp_path / "published"
    with pytest.raises(published.DownloadError, match=f"{name}: SHA-256 [0-9a-f]+, expected"):
        published.fetch(f"file://{source}", out)
    assert not (out / name).exists()
    missing = run_analysis("published", "--url", f"file://{tmp_path}/none", "--out", str(out))
    assert missing.returncode == 2 and "cannot download" in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1
