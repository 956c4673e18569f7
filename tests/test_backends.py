"""The back-end switch: without it a missing back end skips or falls back; with it, fails."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import REPO

PROBE = """
from tests.backends import env_or_fallback, missing

def test_fallback():
    assert env_or_fallback("LANEMAP_NO_SUCH_URL", "sqlite://") == "sqlite://"

def test_missing():
    missing("no such server")
"""


def run_probe(tmp_path, required: str) -> str:
    probe = tmp_path / "test_probe.py"
    probe.write_text(PROBE)
    env = {"PATH": "/usr/bin:/bin", "LANEMAP_REQUIRE_BACKENDS": required, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(tmp_path),
         str(probe)], capture_output=True, text=True, cwd=tmp_path, env=env,
    )  # fmt: skip
    return out.stdout


def test_a_missing_back_end_skips_or_falls_back_by_default(tmp_path):
    assert "1 passed, 1 skipped" in run_probe(tmp_path, "0")


def test_a_missing_back_end_fails_when_back_ends_are_required(tmp_path):
    out = run_probe(tmp_path, "1")
    assert "2 failed" in out and "every back end must be here" in out
