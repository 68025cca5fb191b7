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
//! - the file is created with mode 0600 (its folder 0700): only its owner reads it;
//! - a store is a file of ours: SQLite URIs, `:memory:`, FIFOs, devices and SQLite files
//!   of other programs (another `application_id`, [`APPLICATION_ID`]) are refused before
//!   anything is written.
//!
//! Readers and a writer may use one file at once (WAL): a reader sees the sessions committed
//! before its read began. Waits on a lock are bounded by [`BUSY_TIMEOUT`].

mod date;
mod ids;
mod open;
mod read;
mod records;
mod schema;
mod write;

pub use ids::{COMMON_FIRST_NAMES, check_id_is_code, check_patient_id};
pub use records::{
    CycleRecord, Deleted, LimitName, Limits, LimitsRecord, NewSession, Patient, Session,
};
pub use schema::{
    APPLICATION_ID, BUSY_TIMEOUT, MAX_PATIENT_ID, MAX_TEXT, MIGRATIONS, SCHEMA_VERSION,
};

pub use date::{Date, utc_now_rfc3339};

use rusqlite::{Connection, OpenFlags, TransactionBehavior};
use std::path::{Path, PathBuf};
use thiserror::Error;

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
    /// The disk is full.
    #[error(
        "the disk holding the session store {path} is full: nothing was written; free some space and run the command again"
    )]
    DiskFull {
        /// The file.
        path: PathBuf,
    },
    /// The file or its folder cannot be written.
    #[error("the session store {path} cannot be written: {what}")]
    ReadOnly {
        /// The file.
        path: PathBuf,
        /// What is read-only.
        what: String,
    },
    /// SQLite refused (a corrupt file, a lock held too long).
    #[error("the session store {path}: {source}")]
    Sqlite {
        /// The file.
        path: PathBuf,
        /// What SQLite said.
        #[source]
        source: rusqlite::Error,
    },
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
    pub(crate) conn: Connection,
    pub(crate) path: PathBuf,
    /// The file opened (device, inode).
    identity: Option<(u64, u64)>,
}

impl Store {
    /// Opens the store at `path`, creating it (mode 0600, its folder 0700) if missing, and
    /// brings its schema up to [`SCHEMA_VERSION`]. What is at `path` is checked first
    /// (nothing is written into a file that is not a store): see the module `open`.
    pub fn open(path: &Path) -> Result<Self, StoreError> {
        let open_err = |message: String| StoreError::Open {
            path: path.to_path_buf(),
            message,
        };
        open::check_path_text(path)?;
        let found = open::inspect(path)?;
        open::check_writable(path, &found)?;
        if found == open::Found::Nothing {
            open::create_file(path)?;
        }
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| open_err(e.to_string()))?;
        let mut store = Self {
            conn,
            path: path.to_path_buf(),
            identity: open::identity(path),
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

    /// Whether `path` still names the file this store opened: `false` once it was moved,
    /// deleted or replaced by another file (a write would then go to a file nobody finds
    /// at the path).
    pub fn still_at_path(&self) -> bool {
        self.identity.is_some() && open::identity(&self.path) == self.identity
    }

    /// Opens the store at `path` as it is, without migrating it: for reading a store
    /// another process writes. The file must exist.
    pub fn open_existing(path: &Path) -> Result<Self, StoreError> {
        open::check_path_text(path)?;
        if std::fs::metadata(path).is_err() {
            return Err(StoreError::Open {
                path: path.to_path_buf(),
                message: "no such file (a store is made by `cdpr-aan patients add`)".into(),
            });
        }
        Self::open(path)
    }

    /// Opens an existing store for reading only (`clinic`): the same checks of what is at
    /// `path`, then SQLite's read-only mode, so nothing can be written through it; the
    /// schema must be this build's (a store of an older one is brought up to date by any
    /// writing command, a newer one needs a newer cdpr-aan).
    pub fn open_read_only(path: &Path) -> Result<Self, StoreError> {
        open::check_path_text(path)?;
        if open::inspect(path)? == open::Found::Nothing {
            return Err(StoreError::Open {
                path: path.to_path_buf(),
                message: "no such file (a store is made by `cdpr-aan patients add`)".into(),
            });
        }
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| open::sql_error(path, e))?;
        let store = Self {
            conn,
            path: path.to_path_buf(),
            identity: open::identity(path),
        };
        store
            .conn
            .busy_timeout(BUSY_TIMEOUT)
            .map_err(|e| store.sql(e))?;
        let version = store.schema_version()?;
        if version > SCHEMA_VERSION {
            return Err(StoreError::NewerSchema {
                path: path.to_path_buf(),
                found: version,
                known: SCHEMA_VERSION,
            });
        }
        if version != SCHEMA_VERSION {
            return Err(StoreError::Open {
                path: path.to_path_buf(),
                message: format!(
                    "schema version {version}, older than this cdpr-aan's {SCHEMA_VERSION}: run `cdpr-aan patients list --db ...` once to bring it up to date"
                ),
            });
        }
        Ok(store)
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub(crate) fn sql(&self, source: rusqlite::Error) -> StoreError {
        open::sql_error(&self.path, source)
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
        let path = self.path.clone();
        let sql = |e| open::sql_error(&path, e);
        loop {
            let tx = self
                .conn
                .transaction_with_behavior(TransactionBehavior::Immediate)
                .map_err(sql)?;
            let version: i64 = tx
                .query_row("PRAGMA user_version", [], |r| r.get(0))
                .map_err(sql)?;
            if version > SCHEMA_VERSION {
                return Err(StoreError::NewerSchema {
                    path: path.clone(),
                    found: version,
                    known: SCHEMA_VERSION,
                });
            }
            if version < 0 {
                return Err(StoreError::Open {
                    path: path.clone(),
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
                .map_err(sql)?;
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
}
