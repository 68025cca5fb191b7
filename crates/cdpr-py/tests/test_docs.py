"""Every Python block of docs/python.md runs as written (as a script: `__name__` is
"__main__"), in a temporary folder."""

from __future__ import annotations

import pathlib
import re

import pytest

DOC = pathlib.Path(__file__).resolve().parents[3] / "docs" / "python.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_the_docs_have_python_blocks():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("code", BLOCKS, ids=[b.splitlines()[0][:40] for b in BLOCKS])
def test_docs_block_runs(code, tmp_path, monkeypatch):
    if "gymnasium" in code:
        pytest.importorskip("gymnasium")
    if "dask" in code:
        pytest.importorskip("dask.distributed")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, str(DOC), "exec"), {"__name__": "__main__"})
