"""The session store of ``cdpr-aan`` (docs/sessions.md) as pandas tables.

Reads the SQLite file that ``cdpr-aan patients``, ``simulate --patient`` and
``serve --patient`` write, with Python's own ``sqlite3`` (no Rust): one table of patients,
one of sessions, one of gait cycles. Reading never changes the store, and works while a
session is being recorded (the store is in WAL mode: a read sees the sessions committed
before it began).

>>> from cdpr_aan import sessions
>>> s = sessions.sessions(patient="P017")          # doctest: +SKIP
>>> s.groupby("law").assistance_n_s.mean()         # doctest: +SKIP

Every quantity is in SI units; the per-cycle metrics are those of ``summary.json``
(docs/scenarios.md section 6), one column each.
"""

from __future__ import annotations

import json
import os
import pathlib
import sqlite3
from contextlib import closing
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    import pandas

#: The newest schema version this module reads (``PRAGMA user_version``; version 3 added
#: the file's ``application_id`` and each session's number among its patient's).
SCHEMA_VERSION = 3

__all__ = ["SCHEMA_VERSION", "connect", "cycles", "default_path", "patients", "sessions"]


def default_path() -> pathlib.Path:
    """The store ``cdpr-aan`` uses without ``--db``: ``$CDPR_AAN_DB``, else
    ``$XDG_DATA_HOME/cdpr-aan/sessions.sqlite``, else ``~/.local/share/cdpr-aan/sessions.sqlite``."""
    env = os.environ.get("CDPR_AAN_DB")
    if env:
        return pathlib.Path(env)
    data = os.environ.get("XDG_DATA_HOME")
    base = pathlib.Path(data) if data and os.path.isabs(data) else pathlib.Path.home() / ".local" / "share"
    return base / "cdpr-aan" / "sessions.sqlite"


def connect(path: str | os.PathLike[str] | None = None) -> sqlite3.Connection:
    """An open connection to an existing store (never creates one), after checking its
    schema version. Raises ``FileNotFoundError`` or ``ValueError`` with a sentence."""
    p = pathlib.Path(path) if path is not None else default_path()
    if not p.is_file():
        raise FileNotFoundError(f"no session store at {p} (one is made by `cdpr-aan patients add`)")
    con = sqlite3.connect(f"file:{p}?mode=rw", uri=True, timeout=10.0)
    version = con.execute("PRAGMA user_version").fetchone()[0]
    if version > SCHEMA_VERSION:
        con.close()
        raise ValueError(
            f"the session store {p} has schema version {version}, newer than this cdpr_aan's "
            f"{SCHEMA_VERSION}: use a newer cdpr_aan"
        )
    if version < 1:
        con.close()
        raise ValueError(f"{p} is not a cdpr-aan session store (schema version {version})")
    return con


def _frame(con: sqlite3.Connection, sql: str, params: tuple[Any, ...]) -> "pandas.DataFrame":
    import pandas as pd

    cur = con.execute(sql, params)
    columns = [d[0] for d in cur.description]
    return pd.DataFrame.from_records(cur.fetchall(), columns=columns)


def patients(path: str | os.PathLike[str] | None = None) -> "pandas.DataFrame":
    """One row a patient: ``id``, ``note``, ``created_at``, ``sessions``, ``last_date``."""
    with closing(connect(path)) as con:
        return _frame(
            con,
            """SELECT p.id, p.note, p.created_at, COUNT(s.id) AS sessions, MAX(s.date) AS last_date
               FROM patients p LEFT JOIN sessions s ON s.patient = p.id
               GROUP BY p.id ORDER BY p.id""",
            (),
        )


def sessions(
    path: str | os.PathLike[str] | None = None,
    patient: str | None = None,
    texts: bool = False,
) -> "pandas.DataFrame":
    """One row a session (all patients, or one), by patient, date and order of recording:
    ``id``, ``patient``, ``date`` (a pandas date), ``law``, ``cables``, ``complete``,
    ``trips``, ``trip``, ``cycles_to_converge``, ``weights_norm``, ``folder``, ``cycles``
    and the session means ``assistance_n_s`` (per cycle), ``nn_share``,
    ``rms_position_error_m`` and ``dead_zone_fraction``, as ``cdpr-aan progress`` computes
    them. With ``texts=True`` also the scenario and robot TOML, the summary JSON, the
    final weights CSV and the limits JSON."""
    import pandas as pd

    extra = ", s.scenario_toml, s.robot_toml, s.summary_json, s.final_weights, s.limits_json" if texts else ""
    with closing(connect(path)) as con:
        df = _frame(
            con,
            f"""SELECT s.id, s.patient, s.date, s.recorded_at, s.source, s.scenario_name, s.law,
                       s.cables, s.neurons, s.complete, s.trips, s.trip, s.cycles_to_converge,
                       s.weights_norm, s.folder,
                       COUNT(c.cycle) AS cycles,
                       AVG(c.assistance_n_s) AS assistance_n_s,
                       SUM(c.nn_effort_n_s) / NULLIF(SUM(c.effort_n_s), 0) AS nn_share,
                       SQRT(SUM(c.rms_position_error_m * c.rms_position_error_m * c.samples)
                            / NULLIF(SUM(c.samples), 0)) AS rms_position_error_m,
                       CASE WHEN COUNT(c.dead_zone_s) = COUNT(c.cycle)
                            THEN SUM(c.dead_zone_s) / NULLIF(SUM(c.duration_s), 0) END
                           AS dead_zone_fraction{extra}
                FROM sessions s LEFT JOIN cycles c ON c.session = s.id
                WHERE ?1 IS NULL OR s.patient = ?1
                GROUP BY s.id ORDER BY s.patient, s.date, s.id""",
            (patient,),
        )
    df["date"] = pd.to_datetime(df["date"])
    df["complete"] = df["complete"].astype(bool)
    return df


def cycles(path: str | os.PathLike[str] | None = None, patient: str | None = None) -> "pandas.DataFrame":
    """One row a gait cycle: ``session``, ``patient``, ``date``, ``cycle``, ``dead_zone_s``
    and every metric of the cycle (``effort_integral``, ``assistance_integral``,
    ``rms_position_error_m``, ...: the keys of ``summary.json``'s ``cycles``)."""
    import pandas as pd

    with closing(connect(path)) as con:
        raw = _frame(
            con,
            """SELECT c.session, s.patient, s.date, c.cycle, c.duration_s, c.dead_zone_s, c.metrics_json
               FROM cycles c JOIN sessions s ON s.id = c.session
               WHERE ?1 IS NULL OR s.patient = ?1
               ORDER BY s.patient, s.date, c.session, c.cycle""",
            (patient,),
        )
    metrics = pd.DataFrame.from_records([json.loads(m) for m in raw.pop("metrics_json")])
    metrics = metrics.drop(columns=[c for c in ("cycle",) if c in metrics.columns])
    df = pd.concat([raw.reset_index(drop=True), metrics.reset_index(drop=True)], axis=1)
    df["date"] = pd.to_datetime(df["date"])
    return df
