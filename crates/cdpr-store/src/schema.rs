//! The store's schema (every migration in order, the version a file is brought to) and
//! its limits.

use std::time::Duration;

/// The schema version this build writes (the number of [`MIGRATIONS`]).
pub const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

/// `PRAGMA application_id` of a cdpr-aan store (set by schema version 3): the bytes
/// `cdpr` (0x63647072). An existing SQLite file with another one is not opened.
pub const APPLICATION_ID: i32 = 0x6364_7072;

/// How long a statement waits for another process's lock before it fails.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// Longest patient ID (characters).
pub const MAX_PATIENT_ID: usize = 32;

/// Longest free text (a note, a "by"), in bytes.
pub const MAX_TEXT: usize = 2000;

/// The schema, one step per version: step `k` (0-based) takes a store of version `k` to
/// version `k + 1`. Steps are never edited once released; a change is a new step.
pub const MIGRATIONS: &[&str] = &[
    // version 1: patients, sessions and their cycles
    "CREATE TABLE patients (
        id TEXT PRIMARY KEY NOT NULL,
        note TEXT NOT NULL DEFAULT '',
        created_at TEXT NOT NULL
    ) STRICT;
    CREATE TABLE sessions (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        patient TEXT NOT NULL REFERENCES patients(id) ON DELETE CASCADE,
        date TEXT NOT NULL,
        recorded_at TEXT NOT NULL,
        source TEXT NOT NULL,
        scenario_name TEXT NOT NULL,
        scenario_toml TEXT NOT NULL,
        robot_toml TEXT NOT NULL,
        law TEXT NOT NULL,
        cables INTEGER NOT NULL,
        neurons INTEGER NOT NULL,
        complete INTEGER NOT NULL,
        trips INTEGER NOT NULL,
        trip TEXT,
        cycles_to_converge INTEGER,
        final_weights TEXT NOT NULL,
        weights_norm REAL NOT NULL,
        folder TEXT,
        summary_json TEXT NOT NULL
    ) STRICT;
    CREATE INDEX sessions_by_patient ON sessions(patient, date, id);
    CREATE TABLE cycles (
        session INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
        cycle INTEGER NOT NULL,
        samples INTEGER NOT NULL,
        duration_s REAL NOT NULL,
        effort_n_s REAL NOT NULL,
        weight_support_n_s REAL NOT NULL,
        assistance_n_s REAL NOT NULL,
        nn_effort_n_s REAL NOT NULL,
        rms_position_error_m REAL NOT NULL,
        max_position_error_m REAL NOT NULL,
        metrics_json TEXT NOT NULL,
        PRIMARY KEY (session, cycle)
    ) STRICT;",
    // version 2: therapist limits, what a session ran under, time in the dead zone
    "CREATE TABLE limits (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        patient TEXT NOT NULL REFERENCES patients(id) ON DELETE CASCADE,
        set_at TEXT NOT NULL,
        set_by TEXT NOT NULL,
        gait_period_s REAL,
        dead_zone_width_m REAL,
        assistance_cap_n REAL
    ) STRICT;
    CREATE INDEX limits_by_patient ON limits(patient, id);
    ALTER TABLE sessions ADD COLUMN limits_json TEXT;
    ALTER TABLE cycles ADD COLUMN dead_zone_s REAL;",
    // version 3: the file says it is a cdpr-aan store; each session's number among its
    // patient's (in order of recording)
    "PRAGMA application_id = 1667526770;
    ALTER TABLE sessions ADD COLUMN number INTEGER;
    UPDATE sessions SET number =
        (SELECT COUNT(*) FROM sessions t WHERE t.patient = sessions.patient AND t.id <= sessions.id);",
];
