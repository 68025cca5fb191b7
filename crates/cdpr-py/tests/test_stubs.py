"""The stubs of the native module match it (mypy's stubtest), so an IDE shows the real
signatures, with their units in the docstrings."""

from __future__ import annotations

import subprocess
import sys

import pytest


def test_stubtest_is_clean(tmp_path):
    pytest.importorskip("mypy")
    p = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "cdpr_aan._core"],
        cwd=tmp_path,  # mypy's cache goes there
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stdout + p.stderr
