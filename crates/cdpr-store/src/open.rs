//! What a store file may be, checked before SQLite opens it and before any write: a path
//! of the file system (not an SQLite URI, not `:memory:`), a regular file (not a FIFO, a
//! device or a socket), and either new, empty, or a SQLite file of cdpr-aan's (its
//! `application_id`, or a store of schema 1 or 2 made before the ID was set); and the
//! sentences of what SQLite or the file system refuse (a read-only folder, a full disk).

use crate::{APPLICATION_ID, SCHEMA_VERSION, StoreError};
use rusqlite::{Connection, ErrorCode, OpenFlags};
use std::path::{Path, PathBuf};

/// The tables of cdpr-aan's schema (and SQLite's own, for AUTOINCREMENT).
const OUR_TABLES: &[&str] = &[
    "patients",
    "sessions",
    "cycles",
    "limits",
    "sqlite_sequence",
];

/// The first 16 bytes of every SQLite file.
const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

fn open_err(path: &Path, message: impl Into<String>) -> StoreError {
    StoreError::Open {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The write-ahead log beside `path` (`<file>-wal`).
pub(crate) fn wal_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push("-wal");
    PathBuf::from(s)
}

/// Whether the file at `path` holds `needle`.
pub(crate) fn file_contains(path: &Path, needle: &[u8]) -> bool {
    !needle.is_empty()
        && std::fs::read(path).is_ok_and(|b| b.windows(needle.len()).any(|w| w == needle))
}

/// A store's error from SQLite's: a full disk and a read-only file get their own sentence.
pub(crate) fn sql_error(path: &Path, source: rusqlite::Error) -> StoreError {
    match source.sqlite_error_code() {
        Some(ErrorCode::DiskFull) => StoreError::DiskFull {
            path: path.to_path_buf(),
        },
        Some(ErrorCode::ReadOnly) => StoreError::ReadOnly {
            path: path.to_path_buf(),
            what: "SQLite could not write the file or its journal".into(),
        },
        _ => StoreError::Sqlite {
            path: path.to_path_buf(),
            source,
        },
    }
}

/// What is at a store's path, as far as opening it goes.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Found {
    /// Nothing: the store is made.
    Nothing,
    /// A file of ours, or an empty one.
    Ours,
}

/// Refuses an SQLite URI or `:memory:`: a store is a file.
pub(crate) fn check_path_text(path: &Path) -> Result<(), StoreError> {
    let text = path.to_string_lossy();
    if text.is_empty() {
        return Err(open_err(path, "the path is empty: give the store's file"));
    }
    if text.starts_with(':') && text.ends_with(':') {
        return Err(open_err(
            path,
            "it is an in-memory database, not a file: nothing would be kept (give a file, e.g. --db sessions.sqlite)",
        ));
    }
    if text.len() >= 5 && text[..5].eq_ignore_ascii_case("file:") {
        return Err(open_err(
            path,
            "it is an SQLite URI: give the store's file as a plain path (cdpr-aan's store is a file of its own, with its own settings)",
        ));
    }
    Ok(())
}

/// Looks at what is at `path` before SQLite opens it (so nothing is written into a file
/// that is not a store): refuses a folder, a FIFO, a device, a socket, a file that is not
/// SQLite, and a SQLite file of another program.
pub(crate) fn inspect(path: &Path) -> Result<Found, StoreError> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Found::Nothing),
        Err(e) => return Err(open_err(path, e.to_string())),
    };
    let kind = {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_dir() {
            Some("a folder")
        } else if t.is_fifo() {
            Some("a FIFO (named pipe)")
        } else if t.is_block_device() || t.is_char_device() {
            Some("a device")
        } else if t.is_socket() {
            Some("a socket")
        } else {
            None
        }
    };
    if let Some(kind) = kind {
        return Err(open_err(path, format!("it is {kind}, expected a file")));
    }
    if meta.len() == 0 {
        return Ok(Found::Ours);
    }
    let mut head = [0u8; 100];
    let read = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .map_err(|e| open_err(path, e.to_string()));
    if read.is_err() || &head[..16] != SQLITE_MAGIC {
        return Err(open_err(
            path,
            "it is not a SQLite file, so not a cdpr-aan session store (nothing was written to it)",
        ));
    }
    let app = i32::from_be_bytes([head[68], head[69], head[70], head[71]]);
    if app == APPLICATION_ID {
        return Ok(Found::Ours);
    }
    // the header may predate a write still in the log: ask SQLite, reading only
    let conn = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| open_err(path, e.to_string()))?;
    let facts = (|| -> rusqlite::Result<(i32, i64, Vec<String>)> {
        let app: i32 = conn.query_row("PRAGMA application_id", [], |r| r.get(0))?;
        let version: i64 = conn.query_row("PRAGMA user_version", [], |r| r.get(0))?;
        let mut stmt =
            conn.prepare("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")?;
        let tables = stmt
            .query_map([], |r| r.get(0))?
            .collect::<rusqlite::Result<Vec<String>>>()?;
        Ok((app, version, tables))
    })();
    let (app, version, tables) = facts.map_err(|e| open_err(path, e.to_string()))?;
    if app == APPLICATION_ID {
        return Ok(Found::Ours);
    }
    let ours = tables.iter().all(|t| OUR_TABLES.contains(&t.as_str()));
    let fresh = tables.is_empty() && version == 0;
    let old_store =
        tables.iter().any(|t| t == "patients") && (1..SCHEMA_VERSION).contains(&version);
    if app == 0 && ours && (fresh || old_store) {
        return Ok(Found::Ours);
    }
    let mut shown: Vec<&str> = tables
        .iter()
        .map(String::as_str)
        .filter(|t| !OUR_TABLES.contains(t))
        .take(3)
        .collect();
    if shown.is_empty() {
        shown = tables.iter().map(String::as_str).take(3).collect();
    }
    Err(open_err(
        path,
        format!(
            "it is a SQLite file of another program (application_id {app:#x}, tables {}): cdpr-aan writes only into its own stores, give another --db (nothing was written to it)",
            if shown.is_empty() {
                "none".to_string()
            } else {
                shown.join(", ")
            }
        ),
    ))
}

/// Refuses a store SQLite could read but not write: its folder (where the write-ahead log
/// goes) or the file itself not writable, or a read-only file system.
pub(crate) fn check_writable(path: &Path, found: &Found) -> Result<(), StoreError> {
    use nix::unistd::{AccessFlags, access};
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let readonly = |what: String| StoreError::ReadOnly {
        path: path.to_path_buf(),
        what,
    };
    if dir.exists() && access(dir, AccessFlags::W_OK | AccessFlags::X_OK).is_err() {
        return Err(readonly(format!(
            "its folder {} is not writable (SQLite writes its log beside the file)",
            dir.display()
        )));
    }
    if *found == Found::Ours && access(path, AccessFlags::W_OK).is_err() {
        return Err(readonly("the file is not writable".into()));
    }
    Ok(())
}

/// Creates the store's folder (0700, if missing) and an empty file with mode 0600.
pub(crate) fn create_file(path: &Path) -> Result<(), StoreError> {
    use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
    let io = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::ReadOnlyFilesystem => {
            StoreError::ReadOnly {
                path: path.to_path_buf(),
                what: format!("it cannot be created there ({e})"),
            }
        }
        std::io::ErrorKind::StorageFull => StoreError::DiskFull {
            path: path.to_path_buf(),
        },
        _ => open_err(path, e.to_string()),
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.exists()
    {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)
            .map_err(io)?;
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
        Err(e) => Err(io(e)),
    }
}

/// The file's identity (device, inode), to tell whether the path still names it.
pub(crate) fn identity(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}
