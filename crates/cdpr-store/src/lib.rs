//! # cdpr-store
//!
//! The session store of cdpr-aan: who walked (a pseudonymous patient ID, never a name),
//! every session they walked (date and time, the scenario and robot as texts, the control
//! law, the per-cycle metrics and summary, supervisor trips, the final weights of the
//! network and the run folder) and the limits their therapist set, in one SQLite file.
//!
//! The file is a real database, not files by convention:
//! - a versioned schema (`PRAGMA user_version`) brought up to date by [`MIGRATIONS`] when
//!   opened, each step in its own transaction; a file of a newer version is refused;
//! - WAL mode with `synchronous = FULL`, and every write in one transaction, so a kill at
//!   any moment leaves either the old store or the new one (never half a session);
//! - `secure_delete` on, so deleted rows are overwritten, and [`Store::delete_patient`]
//!   vacuums and truncates the write-ahead log after deleting;
//! - the file is created with mode 0600 (its folder 0700): only its owner reads it.
//!
//! Readers and a writer may use one file at once (WAL): a reader sees the sessions committed
//! before its read began. Waits on a lock are bounded by [`BUSY_TIMEOUT`].

mod date;

pub use date::{Date, utc_now_rfc3339};

use rusqlite::{Connection, OpenFlags, OptionalExtension, TransactionBehavior, params};
use std::path::{Path, PathBuf};
use std::time::Duration;
use thiserror::Error;

/// The schema version this build writes (the number of [`MIGRATIONS`]).
pub const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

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
];

/// What can go wrong with the store, each a sentence naming the culprit.
#[derive(Debug, Error)]
pub enum StoreError {
    /// The file or its folder could not be made or opened.
    #[error("cannot open the session store {path}: {message}")]
    Open {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The file is of a schema newer than this build knows.
    #[error(
        "the session store {path} has schema version {found}, newer than this cdpr-aan's {known}: use a newer cdpr-aan"
    )]
    NewerSchema {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: i64,
        /// Ours.
        known: i64,
    },
    /// A bad patient ID.
    #[error(
        "patient ID `{id}` is invalid: {why} (use a short code of letters, digits, '-' and '_', never a name)"
    )]
    BadPatientId {
        /// The ID as given (shortened).
        id: String,
        /// What is wrong.
        why: &'static str,
    },
    /// No such patient.
    #[error("no patient `{0}` in the session store (see `cdpr-aan patients list`)")]
    NoPatient(String),
    /// The patient exists already.
    #[error("patient `{0}` exists already")]
    PatientExists(String),
    /// A bad value (a date, a text, a limit).
    #[error("{0}")]
    Invalid(String),
    /// SQLite refused (a corrupt file, a full disk, a lock held too long).
    #[error("the session store {path}: {source}")]
    Sqlite {
        /// The file.
        path: PathBuf,
        /// What SQLite said.
        #[source]
        source: rusqlite::Error,
    },
}

/// A patient: a pseudonymous code, a note, when added, and their sessions so far.
#[derive(Clone, Debug, PartialEq)]
pub struct Patient {
    /// The pseudonymous ID.
    pub id: String,
    /// Free text (no names: see docs/sessions.md).
    pub note: String,
    /// When added (RFC 3339, UTC).
    pub created_at: String,
    /// Sessions recorded.
    pub sessions: u32,
    /// Date of the last session.
    pub last_date: Option<String>,
}

/// A therapist's limits for a patient. `None` leaves the scenario's value.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Limits {
    /// Gait-cycle period (s): `trajectory.period`.
    pub gait_period_s: Option<f64>,
    /// Width of the dead zone (m): the error the controller leaves alone.
    pub dead_zone_width_m: Option<f64>,
    /// Cap on the assistance wrench beyond weight support (N, norm of the wrench).
    pub assistance_cap_n: Option<f64>,
}

impl Limits {
    /// Whether no limit is set.
    pub fn is_empty(&self) -> bool {
        self == &Self::default()
    }
}

/// Limits as stored: who set them and when.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitsRecord {
    /// The limits.
    pub limits: Limits,
    /// Who set them (free text: a role or initials).
    pub set_by: String,
    /// When (RFC 3339, UTC).
    pub set_at: String,
}

/// One gait cycle of a session.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CycleRecord {
    /// Cycle number, 1-based.
    pub cycle: u32,
    /// Control samples.
    pub samples: u32,
    /// Length (s).
    pub duration_s: f64,
    /// `sum |tau0| dt` (N s).
    pub effort_n_s: f64,
    /// The part of the effort that holds the body's weight (N s).
    pub weight_support_n_s: f64,
    /// The assistance beyond weight support (N s).
    pub assistance_n_s: f64,
    /// The network's part, `sum |f_hat| dt` (N s).
    pub nn_effort_n_s: f64,
    /// RMS position error (m).
    pub rms_position_error_m: f64,
    /// Largest position error (m).
    pub max_position_error_m: f64,
    /// Time with the position error inside the dead-zone tunnel (s), when measured.
    pub dead_zone_s: Option<f64>,
    /// Every metric of the cycle, as JSON.
    pub metrics_json: String,
}

/// A session to record.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NewSession {
    /// The patient.
    pub patient: String,
    /// The session's date (YYYY-MM-DD).
    pub date: String,
    /// When it was recorded (RFC 3339, UTC).
    pub recorded_at: String,
    /// What made it: `simulate` or `serve`.
    pub source: String,
    /// Scenario name.
    pub scenario_name: String,
    /// The scenario as it ran (TOML).
    pub scenario_toml: String,
    /// The robot (TOML).
    pub robot_toml: String,
    /// Control law (`aan`, `pd`).
    pub law: String,
    /// Cables.
    pub cables: u32,
    /// Neurons of the network.
    pub neurons: u32,
    /// Whether every cycle ran.
    pub complete: bool,
    /// Supervisor trips (0 or 1 today: a trip holds the body to the end).
    pub trips: u32,
    /// The trip in words.
    pub trip: Option<String>,
    /// Cycles to converge into the dead-zone tunnel.
    pub cycles_to_converge: Option<u32>,
    /// `W` at the end (weights.csv text).
    pub final_weights: String,
    /// `|W|_F` at the end.
    pub weights_norm: f64,
    /// The run folder.
    pub folder: Option<String>,
    /// The run's summary.json.
    pub summary_json: String,
    /// The therapist limits the session ran under (JSON), if any.
    pub limits_json: Option<String>,
    /// Its cycles.
    pub cycles: Vec<CycleRecord>,
}

/// A recorded session (its cycles are read with [`Store::cycles`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Session {
    /// Row ID.
    pub id: i64,
    /// Everything recorded (with `cycles` empty).
    pub data: NewSession,
    /// Cycles recorded.
    pub cycle_count: u32,
}

/// Rows removed by [`Store::delete_patient`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Deleted {
    /// Sessions.
    pub sessions: u64,
    /// Cycles.
    pub cycles: u64,
    /// Limits records.
    pub limits: u64,
}

/// Checks a patient ID: 1 to [`MAX_PATIENT_ID`] letters, digits, `-` or `_`, starting with
/// a letter or digit.
pub fn check_patient_id(id: &str) -> Result<(), StoreError> {
    let bad = |why| StoreError::BadPatientId {
        id: id.chars().take(40).collect(),
        why,
    };
    if id.is_empty() {
        return Err(bad("it is empty"));
    }
    if id.chars().count() > MAX_PATIENT_ID {
        return Err(bad("it is longer than 32 characters"));
    }
    if !id
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(bad(
            "it holds a character other than a letter, digit, '-' or '_'",
        ));
    }
    if !id.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Err(bad("it must start with a letter or digit"));
    }
    Ok(())
}

fn check_text(what: &str, text: &str) -> Result<(), StoreError> {
    if text.len() > MAX_TEXT {
        return Err(StoreError::Invalid(format!(
            "{what} is {} bytes long: at most {MAX_TEXT}",
            text.len()
        )));
    }
    if text
        .chars()
        .any(|c| c.is_control() && c != '\n' && c != '\t')
    {
        return Err(StoreError::Invalid(format!(
            "{what} holds a control character"
        )));
    }
    Ok(())
}

/// The default file: `$XDG_DATA_HOME/cdpr-aan/sessions.sqlite`, or
/// `~/.local/share/cdpr-aan/sessions.sqlite`; `None` without either variable.
pub fn default_path() -> Option<PathBuf> {
    let data = std::env::var_os("XDG_DATA_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| {
            std::env::var_os("HOME")
                .map(PathBuf::from)
                .filter(|p| p.is_absolute())
                .map(|h| h.join(".local").join("share"))
        })?;
    Some(data.join("cdpr-aan").join("sessions.sqlite"))
}

/// An open session store.
#[derive(Debug)]
pub struct Store {
    conn: Connection,
    path: PathBuf,
}

impl Store {
    /// Opens the store at `path`, creating it (mode 0600, its folder 0700) if missing, and
    /// brings its schema up to [`SCHEMA_VERSION`].
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        let open_err = |message: String| StoreError::Open {
            path: path.to_path_buf(),
            message,
        };
        if path.is_dir() {
            return Err(open_err("it is a folder, expected a file".into()));
        }
        if !path.exists() {
            create_file(path).map_err(|e| open_err(e.to_string()))?;
        }
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_WRITE
                | OpenFlags::SQLITE_OPEN_NO_MUTEX
                | OpenFlags::SQLITE_OPEN_URI,
        )
        .map_err(|e| open_err(e.to_string()))?;
        let mut store = Self {
            conn,
            path: path.to_path_buf(),
        };
        store.configure().map_err(|e| match e {
            StoreError::Sqlite { source, .. } => open_err(format!(
                "{source} (is it a cdpr-aan session store, and whole?)"
            )),
            other => other,
        })?;
        store.migrate()?;
        Ok(store)
    }

    /// Opens the store at `path` as it is, without migrating it: for reading a store
    /// another process writes. The file must exist.
    pub fn open_existing(path: &Path) -> Result<Self, StoreError> {
        if !path.is_file() {
            return Err(StoreError::Open {
                path: path.to_path_buf(),
                message: "no such file (a store is made by `cdpr-aan patients add`)".into(),
            });
        }
        Self::open(path)
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn sql(&self, source: rusqlite::Error) -> StoreError {
        StoreError::Sqlite {
            path: self.path.clone(),
            source,
        }
    }

    fn configure(&mut self) -> Result<(), StoreError> {
        self.conn
            .busy_timeout(BUSY_TIMEOUT)
            .map_err(|e| self.sql(e))?;
        let mode: String = self
            .conn
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
            .map_err(|e| self.sql(e))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(StoreError::Open {
                path: self.path.clone(),
                message: format!("the file system refused WAL mode (journal mode {mode})"),
            });
        }
        self.conn
            .execute_batch(
                "PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON; PRAGMA secure_delete = ON;",
            )
            .map_err(|e| self.sql(e))
    }

    /// The schema version of the file.
    pub fn schema_version(&self) -> Result<i64, StoreError> {
        self.conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(|e| self.sql(e))
    }

    fn migrate(&mut self) -> Result<(), StoreError> {
        loop {
            let tx = self
                .conn
                .transaction_with_behavior(TransactionBehavior::Immediate)
                .map_err(|e| StoreError::Sqlite {
                    path: self.path.clone(),
                    source: e,
                })?;
            let version: i64 = tx
                .query_row("PRAGMA user_version", [], |r| r.get(0))
                .map_err(|e| StoreError::Sqlite {
                    path: self.path.clone(),
                    source: e,
                })?;
            if version > SCHEMA_VERSION {
                return Err(StoreError::NewerSchema {
                    path: self.path.clone(),
                    found: version,
                    known: SCHEMA_VERSION,
                });
            }
            if version < 0 {
                return Err(StoreError::Open {
                    path: self.path.clone(),
                    message: format!("schema version {version} is not one of cdpr-aan's"),
                });
            }
            if version == SCHEMA_VERSION {
                return Ok(());
            }
            // the step and its version number commit together
            let step = MIGRATIONS[version as usize];
            tx.execute_batch(&format!("{step}\nPRAGMA user_version = {};", version + 1))
                .and_then(|()| tx.commit())
                .map_err(|e| StoreError::Sqlite {
                    path: self.path.clone(),
                    source: e,
                })?;
        }
    }

    /// `PRAGMA integrity_check`: `Ok(())` when the file is whole, else what SQLite found.
    pub fn integrity_check(&self) -> Result<(), StoreError> {
        let mut stmt = self
            .conn
            .prepare("PRAGMA integrity_check")
            .map_err(|e| self.sql(e))?;
        let rows: Vec<String> = stmt
            .query_map([], |r| r.get(0))
            .and_then(|rows| rows.collect())
            .map_err(|e| self.sql(e))?;
        if rows == ["ok"] {
            Ok(())
        } else {
            Err(StoreError::Invalid(format!(
                "the session store {} is damaged: {}",
                self.path.display(),
                rows.join("; ")
            )))
        }
    }

    /// Adds a patient.
    pub fn add_patient(&mut self, id: &str, note: &str) -> Result<(), StoreError> {
        check_patient_id(id)?;
        check_text("the note", note)?;
        let now = utc_now_rfc3339();
        let path = self.path.clone();
        let sql = |e| StoreError::Sqlite {
            path: path.clone(),
            source: e,
        };
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let exists: bool = tx
            .query_row("SELECT 1 FROM patients WHERE id = ?1", [id], |_| Ok(()))
            .optional()
            .map_err(sql)?
            .is_some();
        if exists {
            return Err(StoreError::PatientExists(id.into()));
        }
        tx.execute(
            "INSERT INTO patients (id, note, created_at) VALUES (?1, ?2, ?3)",
            params![id, note, now],
        )
        .map_err(sql)?;
        tx.commit().map_err(sql)
    }

    /// Every patient, by ID.
    pub fn patients(&self) -> Result<Vec<Patient>, StoreError> {
        self.query_patients(None)
    }

    /// One patient.
    pub fn patient(&self, id: &str) -> Result<Patient, StoreError> {
        check_patient_id(id)?;
        self.query_patients(Some(id))?
            .pop()
            .ok_or_else(|| StoreError::NoPatient(id.into()))
    }

    fn query_patients(&self, id: Option<&str>) -> Result<Vec<Patient>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT p.id, p.note, p.created_at, COUNT(s.id), MAX(s.date)
                 FROM patients p LEFT JOIN sessions s ON s.patient = p.id
                 WHERE ?1 IS NULL OR p.id = ?1
                 GROUP BY p.id ORDER BY p.id",
            )
            .map_err(|e| self.sql(e))?;
        stmt.query_map([id], |r| {
            Ok(Patient {
                id: r.get(0)?,
                note: r.get(1)?,
                created_at: r.get(2)?,
                sessions: r.get(3)?,
                last_date: r.get(4)?,
            })
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| self.sql(e))
    }

    /// Deletes the patient and every row of theirs (sessions, cycles, limits), then
    /// reclaims the space (`VACUUM`) and empties the write-ahead log, so no byte of theirs
    /// stays in the file.
    pub fn delete_patient(&mut self, id: &str) -> Result<Deleted, StoreError> {
        check_patient_id(id)?;
        let path = self.path.clone();
        let sql = |e| StoreError::Sqlite {
            path: path.clone(),
            source: e,
        };
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let exists = tx
            .query_row("SELECT 1 FROM patients WHERE id = ?1", [id], |_| Ok(()))
            .optional()
            .map_err(sql)?
            .is_some();
        if !exists {
            return Err(StoreError::NoPatient(id.into()));
        }
        let cycles = tx
            .execute(
                "DELETE FROM cycles WHERE session IN (SELECT id FROM sessions WHERE patient = ?1)",
                [id],
            )
            .map_err(sql)? as u64;
        let sessions = tx
            .execute("DELETE FROM sessions WHERE patient = ?1", [id])
            .map_err(sql)? as u64;
        let limits = tx
            .execute("DELETE FROM limits WHERE patient = ?1", [id])
            .map_err(sql)? as u64;
        tx.execute("DELETE FROM patients WHERE id = ?1", [id])
            .map_err(sql)?;
        tx.commit().map_err(sql)?;
        self.conn
            .execute_batch("VACUUM; PRAGMA wal_checkpoint(TRUNCATE);")
            .map_err(|e| self.sql(e))?;
        Ok(Deleted {
            sessions,
            cycles,
            limits,
        })
    }

    /// Sets the patient's limits (a new record; the history is kept). `set_by` is free
    /// text saying who (a role or initials).
    pub fn set_limits(
        &mut self,
        id: &str,
        limits: &Limits,
        set_by: &str,
    ) -> Result<(), StoreError> {
        check_patient_id(id)?;
        check_text("--by", set_by)?;
        if set_by.trim().is_empty() {
            return Err(StoreError::Invalid(
                "--by is empty: say who sets the limits (a role or initials)".into(),
            ));
        }
        for (name, v) in [
            ("gait period", limits.gait_period_s),
            ("dead-zone width", limits.dead_zone_width_m),
            ("assistance cap", limits.assistance_cap_n),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(StoreError::Invalid(format!(
                    "the {name} limit {v} is invalid: expected a positive number"
                )));
            }
        }
        let now = utc_now_rfc3339();
        let path = self.path.clone();
        let sql = |e| StoreError::Sqlite {
            path: path.clone(),
            source: e,
        };
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let exists = tx
            .query_row("SELECT 1 FROM patients WHERE id = ?1", [id], |_| Ok(()))
            .optional()
            .map_err(sql)?
            .is_some();
        if !exists {
            return Err(StoreError::NoPatient(id.into()));
        }
        tx.execute(
            "INSERT INTO limits (patient, set_at, set_by, gait_period_s, dead_zone_width_m, assistance_cap_n)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![
                id,
                now,
                set_by,
                limits.gait_period_s,
                limits.dead_zone_width_m,
                limits.assistance_cap_n
            ],
        )
        .map_err(sql)?;
        tx.commit().map_err(sql)
    }

    /// Every limits record of the patient, oldest first.
    pub fn limits_history(&self, id: &str) -> Result<Vec<LimitsRecord>, StoreError> {
        self.patient(id)?;
        let mut stmt = self
            .conn
            .prepare(
                "SELECT gait_period_s, dead_zone_width_m, assistance_cap_n, set_by, set_at
                 FROM limits WHERE patient = ?1 ORDER BY id",
            )
            .map_err(|e| self.sql(e))?;
        stmt.query_map([id], |r| {
            Ok(LimitsRecord {
                limits: Limits {
                    gait_period_s: r.get(0)?,
                    dead_zone_width_m: r.get(1)?,
                    assistance_cap_n: r.get(2)?,
                },
                set_by: r.get(3)?,
                set_at: r.get(4)?,
            })
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| self.sql(e))
    }

    /// The patient's limits in force (the last record), if any.
    pub fn limits(&self, id: &str) -> Result<Option<LimitsRecord>, StoreError> {
        Ok(self.limits_history(id)?.pop())
    }

    /// Records a session and its cycles in one transaction: a kill leaves either no trace
    /// of it or all of it. Returns its row ID.
    pub fn record_session(&mut self, s: &NewSession) -> Result<i64, StoreError> {
        check_patient_id(&s.patient)?;
        Date::parse(&s.date)?;
        let path = self.path.clone();
        let sql = |e| StoreError::Sqlite {
            path: path.clone(),
            source: e,
        };
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let exists = tx
            .query_row("SELECT 1 FROM patients WHERE id = ?1", [&s.patient], |_| {
                Ok(())
            })
            .optional()
            .map_err(sql)?
            .is_some();
        if !exists {
            return Err(StoreError::NoPatient(s.patient.clone()));
        }
        tx.execute(
            "INSERT INTO sessions (patient, date, recorded_at, source, scenario_name,
                 scenario_toml, robot_toml, law, cables, neurons, complete, trips, trip,
                 cycles_to_converge, final_weights, weights_norm, folder, summary_json, limits_json)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19)",
            params![
                s.patient,
                s.date,
                s.recorded_at,
                s.source,
                s.scenario_name,
                s.scenario_toml,
                s.robot_toml,
                s.law,
                s.cables,
                s.neurons,
                s.complete,
                s.trips,
                s.trip,
                s.cycles_to_converge,
                s.final_weights,
                s.weights_norm,
                s.folder,
                s.summary_json,
                s.limits_json
            ],
        )
        .map_err(sql)?;
        let id = tx.last_insert_rowid();
        {
            let mut stmt = tx
                .prepare(
                    "INSERT INTO cycles (session, cycle, samples, duration_s, effort_n_s,
                         weight_support_n_s, assistance_n_s, nn_effort_n_s,
                         rms_position_error_m, max_position_error_m, metrics_json, dead_zone_s)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
                )
                .map_err(sql)?;
            for c in &s.cycles {
                stmt.execute(params![
                    id,
                    c.cycle,
                    c.samples,
                    c.duration_s,
                    c.effort_n_s,
                    c.weight_support_n_s,
                    c.assistance_n_s,
                    c.nn_effort_n_s,
                    c.rms_position_error_m,
                    c.max_position_error_m,
                    c.metrics_json,
                    c.dead_zone_s
                ])
                .map_err(sql)?;
            }
        }
        tx.commit().map_err(sql)?;
        Ok(id)
    }

    /// The patient's sessions, by date then order of recording.
    pub fn sessions(&self, id: &str) -> Result<Vec<Session>, StoreError> {
        self.patient(id)?;
        let mut stmt = self
            .conn
            .prepare(
                "SELECT s.id, patient, date, recorded_at, source, scenario_name, scenario_toml,
                        robot_toml, law, cables, neurons, complete, trips, trip,
                        cycles_to_converge, final_weights, weights_norm, folder, summary_json,
                        limits_json, (SELECT COUNT(*) FROM cycles c WHERE c.session = s.id)
                 FROM sessions s WHERE patient = ?1 ORDER BY date, s.id",
            )
            .map_err(|e| self.sql(e))?;
        stmt.query_map([id], |r| {
            Ok(Session {
                id: r.get(0)?,
                data: NewSession {
                    patient: r.get(1)?,
                    date: r.get(2)?,
                    recorded_at: r.get(3)?,
                    source: r.get(4)?,
                    scenario_name: r.get(5)?,
                    scenario_toml: r.get(6)?,
                    robot_toml: r.get(7)?,
                    law: r.get(8)?,
                    cables: r.get(9)?,
                    neurons: r.get(10)?,
                    complete: r.get(11)?,
                    trips: r.get(12)?,
                    trip: r.get(13)?,
                    cycles_to_converge: r.get(14)?,
                    final_weights: r.get(15)?,
                    weights_norm: r.get(16)?,
                    folder: r.get(17)?,
                    summary_json: r.get(18)?,
                    limits_json: r.get(19)?,
                    cycles: Vec::new(),
                },
                cycle_count: r.get(20)?,
            })
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| self.sql(e))
    }

    /// The patient's last completed session (by date, then order of recording), if any.
    pub fn last_completed_session(&self, id: &str) -> Result<Option<Session>, StoreError> {
        Ok(self
            .sessions(id)?
            .into_iter()
            .rev()
            .find(|s| s.data.complete))
    }

    /// The cycles of session `session`, in order.
    pub fn cycles(&self, session: i64) -> Result<Vec<CycleRecord>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT cycle, samples, duration_s, effort_n_s, weight_support_n_s,
                        assistance_n_s, nn_effort_n_s, rms_position_error_m,
                        max_position_error_m, dead_zone_s, metrics_json
                 FROM cycles WHERE session = ?1 ORDER BY cycle",
            )
            .map_err(|e| self.sql(e))?;
        stmt.query_map([session], |r| {
            Ok(CycleRecord {
                cycle: r.get(0)?,
                samples: r.get(1)?,
                duration_s: r.get(2)?,
                effort_n_s: r.get(3)?,
                weight_support_n_s: r.get(4)?,
                assistance_n_s: r.get(5)?,
                nn_effort_n_s: r.get(6)?,
                rms_position_error_m: r.get(7)?,
                max_position_error_m: r.get(8)?,
                dead_zone_s: r.get(9)?,
                metrics_json: r.get(10)?,
            })
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| self.sql(e))
    }

    /// How many rows of each table mention the patient (0 everywhere after a delete).
    pub fn rows_of(&self, id: &str) -> Result<u64, StoreError> {
        self.conn
            .query_row(
                "SELECT (SELECT COUNT(*) FROM patients WHERE id = ?1)
                      + (SELECT COUNT(*) FROM sessions WHERE patient = ?1)
                      + (SELECT COUNT(*) FROM cycles WHERE session IN
                            (SELECT id FROM sessions WHERE patient = ?1))
                      + (SELECT COUNT(*) FROM limits WHERE patient = ?1)",
                [id],
                |r| r.get(0),
            )
            .map_err(|e| self.sql(e))
    }
}

/// Creates the store's folder (0700, if missing) and an empty file with mode 0600.
fn create_file(path: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.exists()
    {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)?;
    }
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
    {
        Ok(_) => Ok(()),
        // another process made it first
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(()),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patient_ids_are_short_codes() {
        for ok in ["P01", "a", "site-3_017", "X".repeat(32).as_str()] {
            assert!(check_patient_id(ok).is_ok(), "{ok}");
        }
        for bad in ["", "Jane Doe", "é1", "-x", "_x", "a/b", &"X".repeat(33)] {
            assert!(check_patient_id(bad).is_err(), "{bad}");
        }
    }
}
