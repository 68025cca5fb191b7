//! The files the view reads from a results folder: only regular files inside it, opened
//! without following symbolic links, and none larger than the input cap.

use anyhow::{Context, Result, bail};
use std::fs::File;
use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Largest file the view reads (the input cap of every command).
pub const MAX_FILE_BYTES: u64 = cdpr_sim::MAX_INPUT_BYTES;

/// Opens `dir/name` for reading if it is there: `Ok(None)` when there is no such entry, an
/// error with one sentence when it is a symbolic link, not a regular file, or larger than
/// [`MAX_FILE_BYTES`] (`limit` bytes if smaller).
pub fn open(dir: &Path, name: &str, limit: u64) -> Result<Option<(File, u64)>> {
    let path = dir.join(name);
    let shown = path.display();
    let Ok(meta) = std::fs::symlink_metadata(&path) else {
        return Ok(None);
    };
    if meta.file_type().is_symlink() {
        bail!("{shown} is a symbolic link: the view reads only the folder's own files");
    }
    if !meta.is_file() {
        bail!("{shown} is not a regular file: the view reads only the folder's own files");
    }
    // no link, no FIFO raced in between the look and the open
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags((nix::fcntl::OFlag::O_NOFOLLOW | nix::fcntl::OFlag::O_NONBLOCK).bits())
        .open(&path)
        .with_context(|| format!("cannot read {shown}"))?;
    let meta = file
        .metadata()
        .with_context(|| format!("cannot read {shown}"))?;
    if !meta.is_file() {
        bail!("{shown} is not a regular file: the view reads only the folder's own files");
    }
    let limit = limit.min(MAX_FILE_BYTES);
    if meta.len() > limit {
        bail!(
            "{shown} has {} bytes, more than the {} MB the view reads",
            meta.len(),
            limit >> 20
        );
    }
    Ok(Some((file, meta.len())))
}

/// The whole of `dir/name` (see [`open`]), at most `limit` bytes even if it grows.
pub fn read(dir: &Path, name: &str, limit: u64) -> Result<Option<Vec<u8>>> {
    let Some((file, len)) = open(dir, name, limit)? else {
        return Ok(None);
    };
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit.min(MAX_FILE_BYTES))
        .read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {}", dir.join(name).display()))?;
    Ok(Some(bytes))
}

/// Whether `dir/name` is a regular file (not a link to one).
pub fn is_file(dir: &Path, name: &str) -> bool {
    std::fs::symlink_metadata(dir.join(name)).is_ok_and(|m| m.is_file())
}

/// A reader that fails with a sentence at the first line longer than `max` bytes, so a
/// file without newlines is refused instead of read into one string.
pub struct Lines<R> {
    inner: std::io::BufReader<R>,
    max: usize,
    what: String,
}

impl<R: Read> Lines<R> {
    /// Lines of `inner`, each at most `max` bytes; `what` names the file in errors.
    pub fn new(inner: R, max: usize, what: String) -> Self {
        Self {
            inner: std::io::BufReader::new(inner),
            max,
            what,
        }
    }

    /// The next line without its newline, `None` at the end.
    pub fn next_line(&mut self) -> Result<Option<String>> {
        use std::io::BufRead;
        let mut buf = Vec::new();
        let n = (&mut self.inner)
            .take(self.max as u64 + 1)
            .read_until(b'\n', &mut buf)
            .with_context(|| format!("cannot read {}", self.what))?;
        if n == 0 {
            return Ok(None);
        }
        if buf.last() == Some(&b'\n') {
            buf.pop();
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
        } else if buf.len() > self.max {
            bail!(
                "{} has a line longer than {} bytes: it is not a time series of cdpr-aan",
                self.what,
                self.max
            );
        }
        Ok(Some(String::from_utf8_lossy(&buf).into_owned()))
    }
}
