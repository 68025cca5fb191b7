"""`cdpr_aan.benchmark` against `cdpr-aan benchmark`: the same runs, the same numbers (the
CLI binary is target/release/cdpr-aan or $CDPR_AAN_BIN)."""

from __future__ import annotations

import csv
import os
import pathlib
import subprocess

import numpy as np
import pytest

import cdpr_aan as c

ROOT = pathlib.Path(__file__).resolve().parents[3]
BIN = os.environ.get("CDPR_AAN_BIN", str(ROOT / "target" / "release" / "cdpr-aan"))


def test_benchmark_is_the_cli_leaderboard(tmp_path):
    pytest.importorskip("pandas")
    df = c.benchmark(laws=["aan", "pd"], abilities=[0.1, 0.9], subjects=["resisting"], cycles=1)
    runs, summary = df[df.row == "run"], df[df.row == "summary"]
    # two laws: the able subject at two abilities, the resisting one once (no ability)
    assert len(runs) == 6 and list(summary.law) == ["aan", "pd"]
    assert runs[runs.subject == "resisting"].ability.isna().all()
    # PD from zero weights against the resisting subject is held by the supervisor: a
    # result, with its reason
    assert runs[runs.law == "aan"].failed.isna().all()
    assert list(runs[runs.failed.notna()].failed) == ["supervisor holding (outside_workspace)"]
    out = tmp_path / "bench"
    subprocess.run(
        [BIN, "benchmark", "--no-tune", "--laws", "aan,pd", "--abilities", "0.1:0.9:2",
         "--subjects", "resisting", "--cycles", "1", "--out", str(out)],
        check=True, capture_output=True,
    )
    with open(out / "leaderboard.csv", newline="") as f:
        cli_rows = list(csv.DictReader(f))
    cli_runs = [r for r in cli_rows if r["row"] == "run"]
    assert [r["law"] for r in cli_runs] == list(runs.law)
    # the CLI writes every float with all its digits: equal to the last bit
    np.testing.assert_array_equal([float(r["effort_n_s"]) for r in cli_runs], runs.effort_n_s)
    np.testing.assert_array_equal([float(r["rms_error_m"]) for r in cli_runs], runs.rms_error_m)
    cli_summary = [r for r in cli_rows if r["row"] == "summary"]
    assert [float(r["as_needed_index"]) for r in cli_summary] == list(summary.as_needed_index)
    assert [r["crosses_pd"] for r in cli_summary] == list(summary.crosses_pd)


def test_benchmark_refuses_what_it_cannot_run():
    with pytest.raises(c.ConfigError, match="`nope` is not a control law"):
        c.benchmark(laws=["aan", "nope"])
    with pytest.raises(c.ConfigError, match="recording: the subject `recorded` needs one"):
        c.benchmark(subjects=["recorded"])
    with pytest.raises(c.ConfigError, match="outside"):
        c.benchmark(abilities=[1.5])
    with pytest.raises(c.ConfigError, match="cycles: 0 is invalid"):
        c.benchmark(cycles=0)
