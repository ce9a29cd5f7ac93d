"""Headless Chromium for the tests that look at a page as a reader does."""

from __future__ import annotations

import os
import shutil

import pytest

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars")


def chromium() -> str:
    """Debian's headless Chromium (`.ci/run` installs it; there the test may not skip)."""
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        if os.environ.get("HPO_RS_REQUIRE_CHROMIUM"):
            pytest.fail("HPO_RS_REQUIRE_CHROMIUM is set but no chromium is installed")
        pytest.skip("no headless chromium here (Debian: apt-get install chromium)")
    return found
