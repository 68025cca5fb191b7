"""cdpr_aan.sessions reads the session store the CLI writes (docs/sessions.md) into pandas,
with Python's own sqlite3. The CLI binary is target/release/cdpr-aan (or $CDPR_AAN_BIN)."""

from __future__ import annotations

import csv
import os
import pathlib
import sqlite3
import subprocess

import pytest

pd = pytest.importorskip("pandas")

from cdpr_aan import sessions  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[3]
BIN = os.environ.get("CDPR_AAN_BIN", str(ROOT / "target" / "release" / "cdpr-aan"))

SCENARIO = """name = "visit"
cycles = 2
[trajectory]
kind = "gait"
period = 3.0
[controller]
law = "aan"
rho = 0.1
accel_filter_time = 0.0
[subject]
kind = "able"
ability = {ability}
"""


def cli(*args: str) -> str:
    return subprocess.run([BIN, *args], check=True, capture_output=True, text=True).stdout


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> pathlib.Path:
    """A store with one patient and three resumed sessions, and one patient without."""
    d = tmp_path_factory.mktemp("store")
    db = d / "sessions.sqlite"
    cli("patients", "add", "P01", "--note", "simulated", "--db", str(db))
    cli("patients", "add", "P02", "--db", str(db))
    for k, (date, ability) in enumerate([("2026-01-05", 0.3), ("2026-01-07", 0.6), ("2026-01-09", 0.9)]):
        scenario = d / f"visit{k}.toml"
        scenario.write_text(SCENARIO.format(ability=ability))
        args = ["simulate", str(scenario), "--summary-only", "--patient", "P01", "--date", date,
                "--out", str(d / f"run{k}"), "--db", str(db)]
        cli(*args, *(["--resume"] if k else []))
    cli("progress", "P01", "--out", str(d / "progress"), "--db", str(db))
    return db


def test_patients_and_sessions_read_back(store):
    p = sessions.patients(store)
    assert list(p["id"]) == ["P01", "P02"]
    assert list(p["sessions"]) == [3, 0]
    s = sessions.sessions(store, patient="P01")
    assert len(s) == 3 and (s["law"] == "aan").all() and s["complete"].all()
    assert s["date"].is_monotonic_increasing
    assert (s["cycles"] == 2).all()
    assert "scenario_toml" not in s and "scenario_toml" in sessions.sessions(store, texts=True)


def test_session_means_equal_the_cli_progress_report(store):
    s = sessions.sessions(store, patient="P01")
    with open(store.parent / "progress" / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    for col in ["assistance_n_s", "nn_share", "rms_position_error_m", "dead_zone_fraction"]:
        want = [float(r[col]) for r in rows]
        assert s[col].tolist() == pytest.approx(want, rel=1e-12), col


def test_cycles_carry_every_metric(store):
    c = sessions.cycles(store, patient="P01")
    assert len(c) == 6
    for col in ["assistance_integral", "effort_integral", "rms_position_error_m", "dead_zone_s", "cycle"]:
        assert col in c, col
    # the session mean of the cycles' assistance is the sessions table's
    means = c.groupby("session")["assistance_integral"].mean().tolist()
    assert means == pytest.approx(sessions.sessions(store, "P01")["assistance_n_s"].tolist())


def test_a_missing_or_newer_store_is_one_clear_error(tmp_path, store):
    with pytest.raises(FileNotFoundError, match="no session store"):
        sessions.patients(tmp_path / "none.sqlite")
    assert not (tmp_path / "none.sqlite").exists()
    newer = tmp_path / "newer.sqlite"
    con = sqlite3.connect(newer)
    con.execute(f"PRAGMA user_version = {sessions.SCHEMA_VERSION + 1}")
    con.close()
    with pytest.raises(ValueError, match="newer than this"):
        sessions.sessions(newer)
