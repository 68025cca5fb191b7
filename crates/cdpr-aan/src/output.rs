//! Results folders: the lock, the staging folder published in one rename, atomic writes,
//! and the progress bar.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

/// Writes `contents` to `path` atomically: a temporary name in the same folder, then rename,
/// so an interrupted run never leaves a truncated file, and a failed write (a full disk)
/// leaves no temporary file.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("out")
    ));
    let written = std::fs::File::create(&tmp).and_then(|mut f| f.write_all(contents));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("cannot write {}", tmp.display()));
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e)
            .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()));
    }
    Ok(())
}

/// Whether `dir` holds a `manifest.json` written by this program (the mark of a folder it
/// made and may replace).
fn made_by_us(dir: &Path) -> bool {
    let path = dir.join("manifest.json");
    let Ok(meta) = std::fs::symlink_metadata(&path) else {
        return false;
    };
    if !meta.is_file() || meta.len() > 16 << 20 {
        return false;
    }
    std::fs::read(&path)
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .is_some_and(|v| v["tool"] == "cdpr-aan")
}

/// The file that links a published folder to the session store: `simulate --patient` and
/// `serve --patient` write it into the staging folder, so the folder says it is a
/// patient's recorded session (its patient, date and store).
pub const SESSION_MARK: &str = "session-record.json";

/// What marks a folder as a recorded session, which no command replaces or writes into: a
/// robot's `session.mcap`, a `sensors.csv` (what `calibrate` reads), or [`SESSION_MARK`]
/// (a session of the store). The first one present, if any.
pub fn recorded_session(dir: &Path) -> Option<&'static str> {
    ["session.mcap", "sensors.csv", SESSION_MARK]
        .into_iter()
        .find(|name| std::fs::symlink_metadata(dir.join(name)).is_ok())
}

/// Whether `target` is the working folder or holds it.
fn holds_working_folder(target: &Path) -> bool {
    let (Ok(cwd), Ok(t)) = (
        std::env::current_dir().and_then(std::fs::canonicalize),
        std::fs::canonicalize(target),
    ) else {
        return false;
    };
    cwd.starts_with(t)
}

/// The rule of every `--out` folder, checked before any work: a new path, an empty folder
/// or a folder this program made (it holds our `manifest.json`) may be replaced, unless it
/// holds a recorded session ([`recorded_session`]); a file, a symbolic link, a recorded
/// session, a folder holding anything else, or a folder that holds the working folder is
/// refused with one sentence naming what is there. Nothing is touched.
pub fn check_target(target: &Path) -> Result<()> {
    let shown = target.display();
    let Ok(meta) = std::fs::symlink_metadata(target) else {
        return Ok(()); // new: made when published
    };
    if meta.file_type().is_symlink() {
        bail!(
            "{shown} is a symbolic link: give the real folder (results are never written through a link)"
        );
    }
    if !meta.is_dir() {
        bail!(
            "--out {shown} is an existing file ({} bytes), not a results folder: give a new or empty folder (nothing was touched)",
            meta.len()
        );
    }
    if holds_working_folder(target) {
        bail!(
            "--out {shown} is the folder you are in, or holds it: results replace their folder whole, so give a folder of their own, e.g. --out results/run (nothing was touched)"
        );
    }
    if let Some(name) = recorded_session(target) {
        bail!(
            "--out {shown} holds a recorded session ({name}): a recorded session is never replaced or written into, so give a new folder (nothing was touched)"
        );
    }
    let mut entries: Vec<String> = std::fs::read_dir(target)
        .with_context(|| format!("cannot read {shown}"))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if entries.is_empty() || made_by_us(target) {
        return Ok(());
    }
    entries.sort();
    let more = match entries.len() {
        1 => String::new(),
        n => format!(" and {} more", n - 1),
    };
    bail!(
        "--out {shown} holds files this program did not make ({}{more}): results replace their folder whole, so give a new or empty folder (nothing was touched)",
        entries[0]
    );
}

/// Refuses an `--out` folder that is the folder `input` or lies inside it: a command never
/// writes into what it reads. (A file as `input` is kept by [`check_target`], which
/// refuses a file as `--out`.)
pub fn check_not_inside(target: &Path, input: &Path, what: &str) -> Result<()> {
    if !input.is_dir() {
        return Ok(());
    }
    let folder = input.to_path_buf();
    let (Ok(input), Ok(out)) = (
        std::fs::canonicalize(&folder),
        std::path::absolute(target).map(|t| {
            // the nearest existing ancestor, resolved; the rest as given
            let mut base = t.clone();
            let mut rest = Vec::new();
            while std::fs::canonicalize(&base).is_err() {
                match (base.file_name(), base.parent()) {
                    (Some(n), Some(p)) => {
                        rest.push(n.to_os_string());
                        base = p.to_path_buf();
                    }
                    _ => break,
                }
            }
            let mut resolved = std::fs::canonicalize(&base).unwrap_or(base);
            resolved.extend(rest.iter().rev());
            resolved
        }),
    ) else {
        return Ok(());
    };
    if out.starts_with(&input) {
        bail!(
            "--out {} is {what} ({}) or inside it: a command never writes into its input, so give a folder of its own (nothing was touched)",
            target.display(),
            folder.display()
        );
    }
    Ok(())
}

/// The rule of an `--html`-like output file: a new path, or a file this program wrote
/// (it starts with `mark`); anything else is refused with one sentence.
pub fn check_target_file(target: &Path, mark: &[u8]) -> Result<()> {
    let shown = target.display();
    let Ok(meta) = std::fs::symlink_metadata(target) else {
        return Ok(());
    };
    if meta.file_type().is_symlink() {
        bail!("{shown} is a symbolic link: give a real file name (nothing was touched)");
    }
    if meta.is_dir() {
        bail!(
            "{shown} is a folder: give a file name, e.g. {shown}/view.html (nothing was touched)"
        );
    }
    let mut head = vec![0u8; mark.len()];
    let ours = std::fs::File::open(target)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .is_ok()
        && head == mark;
    if !ours {
        bail!(
            "{shown} exists and was not written by this program ({} bytes): give a new file name (nothing was touched)",
            meta.len()
        );
    }
    Ok(())
}

/// The file name of `target` and its parent folder (created if missing).
fn name_and_parent(target: &Path) -> Result<(String, PathBuf)> {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let parent = target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    std::fs::create_dir_all(&parent)
        .with_context(|| format!("cannot create folder {}", parent.display()))?;
    Ok((name, parent))
}

/// A fresh, empty staging folder beside `target` (same file system, so the final rename is
/// atomic): `.<name>.tmp-<pid>`, removed first if a crashed run left it.
fn staging_dir(target: &Path) -> Result<std::path::PathBuf> {
    let (name, parent) = name_and_parent(target)?;
    let staging = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    if staging.exists() {
        std::fs::remove_dir_all(&staging)
            .with_context(|| format!("cannot remove {}", staging.display()))?;
    }
    std::fs::create_dir(&staging)
        .with_context(|| format!("cannot create folder {}", staging.display()))?;
    Ok(staging)
}

/// Set by Ctrl-C (SIGINT) and SIGTERM: long work stops at the next sample and removes what
/// it staged; `serve` holds the body first.
pub static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether Ctrl-C was pressed.
pub fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed)
}

/// Staging folders and locks of the output folders being written, for [`abandon`].
static STAGED: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn staged(path: &Path, add: bool) {
    if let Ok(mut list) = STAGED.lock() {
        if add {
            list.push(path.to_path_buf());
        } else {
            list.retain(|p| p != path);
        }
    }
}

/// Removes every staging folder and lock of this process, for an exit that will not
/// unwind (an interruption that work did not notice in time): the previous results stay.
pub fn abandon() {
    if let Ok(list) = STAGED.lock() {
        for p in list.iter() {
            if p.is_dir() {
                let _ = std::fs::remove_dir_all(p);
            } else {
                let _ = std::fs::remove_file(p);
            }
        }
    }
}

/// Exclusive right to write one results folder, held for a run: an advisory lock
/// (`flock`) on the file `.<name>.lock` beside the folder, which holds the writer's process
/// id for the refusal message. The kernel releases the lock when its process ends, killed or
/// not, so a dead writer's lock is free without any guessing; a second live writer is
/// refused with a sentence. Dropping it removes the lock file and any staging folder not
/// published.
#[derive(Debug)]
pub struct OutputFolder {
    target: PathBuf,
    lock: PathBuf,
    staging: Option<PathBuf>,
    held: Option<nix::fcntl::Flock<std::fs::File>>,
}

/// Takes the lock on `path`, or says who holds it.
fn take_lock(path: &Path, target: &Path) -> Result<nix::fcntl::Flock<std::fs::File>> {
    use nix::fcntl::{Flock, FlockArg};
    use std::os::unix::fs::MetadataExt;
    loop {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(path)
            .with_context(|| format!("cannot lock {}", target.display()))?;
        match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
            Ok(mut held) => {
                // a finishing writer unlinks the file it held: lock the one at the path now
                let ours = held.metadata().map(|m| m.ino()).ok();
                let there = std::fs::metadata(path).map(|m| m.ino()).ok();
                if ours.is_none() || ours != there {
                    continue;
                }
                let _ = held.set_len(0);
                let _ = writeln!(held, "{}", std::process::id());
                return Ok(held);
            }
            Err((_, nix::errno::Errno::EWOULDBLOCK)) => {
                let owner = std::fs::read_to_string(path).unwrap_or_default();
                anyhow::bail!(
                    "another cdpr-aan (process {}) is writing {}: wait for it, or give another --out",
                    owner.trim(),
                    target.display()
                );
            }
            Err((_, e)) => {
                return Err(std::io::Error::from(e))
                    .with_context(|| format!("cannot lock {}", target.display()));
            }
        }
    }
}

impl OutputFolder {
    /// Locks `target` and makes a fresh staging folder to write into.
    /// Refuses a target that [`check_target`] refuses, before anything is touched.
    pub fn begin(target: &Path) -> Result<Self> {
        check_target(target)?;
        let (name, parent) = name_and_parent(target)?;
        let lock = parent.join(format!(".{name}.lock"));
        let held = take_lock(&lock, target)?;
        staged(&lock, true);
        // staging folders of killed runs, now that nobody else writes here; a previous
        // folder left aside by a crash mid-publish goes back in place first; a recorded
        // session (which no rerun re-makes) is kept aside, visible, never deleted
        if let Ok(entries) = std::fs::read_dir(&parent) {
            let prefix = format!(".{name}.tmp-");
            for e in entries.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.starts_with(&prefix) {
                    if n.ends_with(".old") && !target.exists() {
                        let _ = std::fs::rename(e.path(), target);
                    } else if !keep_recorded(&e.path(), target, "a run that died") {
                        let _ = std::fs::remove_dir_all(e.path());
                    }
                }
            }
        }
        let mut folder = Self {
            target: target.to_path_buf(),
            lock,
            staging: None,
            held: Some(held),
        };
        let staging = staging_dir(target)?;
        staged(&staging, true);
        folder.staging = Some(staging);
        Ok(folder)
    }

    /// The staging folder to write every file into.
    pub fn path(&self) -> &Path {
        self.staging.as_deref().unwrap_or(&self.target)
    }

    /// The error of an interrupted run: the staging folder goes (with `self`) and the
    /// target is unchanged.
    pub fn unchanged(self) -> anyhow::Error {
        anyhow::anyhow!("interrupted: {} is unchanged", self.target.display())
    }

    /// [`OutputFolder::publish`], unless Ctrl-C was pressed: then nothing is published and
    /// the error says the target is unchanged. (`serve` publishes an interrupted session.)
    pub fn publish_unless_interrupted(self) -> Result<()> {
        if interrupted() {
            return Err(self.unchanged());
        }
        self.publish()
    }

    /// Moves the complete staging folder into place (the old folder, if any, is replaced
    /// in one rename after being moved aside).
    /// The target is checked again first: files a user put there during the run are never
    /// replaced (the results are then kept beside it, and the error says where).
    pub fn publish(mut self) -> Result<()> {
        if let Some(staging) = self.staging.take() {
            staged(&staging, false);
            if let Err(e) = check_target(&self.target) {
                return Err(match move_aside(&staging, &self.target, "new") {
                    Some(aside) => e.context(format!(
                        "{} changed during the run; the results are in {}",
                        self.target.display(),
                        aside.display()
                    )),
                    None => e,
                });
            }
            publish_dir(&staging, &self.target)?;
        }
        Ok(())
    }
}

impl Drop for OutputFolder {
    fn drop(&mut self) {
        if let Some(staging) = self.staging.take() {
            staged(&staging, false);
            if !keep_recorded(&staging, &self.target, "this run") {
                let _ = std::fs::remove_dir_all(staging);
            }
        }
        staged(&self.lock, false);
        // unlink while still holding it, then release: a waiting writer re-checks the path
        let _ = std::fs::remove_file(&self.lock);
        drop(self.held.take());
    }
}

/// Keeps a staging folder that holds a recorded `session.mcap` (data of a robot, which no
/// rerun re-makes): it is moved aside to `<target>.partial-<k>` beside `target` and the
/// place is said on standard error. Returns whether it was kept. Staging folders without
/// one hold only what a rerun writes again, and are not kept.
fn keep_recorded(staging: &Path, target: &Path, whose: &str) -> bool {
    let recorded = std::fs::symlink_metadata(staging.join("session.mcap"))
        .is_ok_and(|m| m.is_file() && m.len() > cdpr_io::session_log::EMPTY_LOG_BYTES);
    if !recorded {
        return false;
    }
    match move_aside(staging, target, "partial") {
        Some(aside) => eprintln!(
            "note: the unfinished session of {whose} is kept in {} (`cdpr-aan view` opens it)",
            aside.display()
        ),
        None => eprintln!(
            "note: the unfinished session of {whose} is left in {}",
            staging.display()
        ),
    }
    true
}

/// Renames `staging` to the first free `<target>.<what>-<k>` beside `target`.
fn move_aside(staging: &Path, target: &Path, what: &str) -> Option<PathBuf> {
    let name = target
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy().into_owned());
    let parent = staging.parent().unwrap_or(Path::new("."));
    (1..10_000)
        .map(|k| parent.join(format!("{name}.{what}-{k}")))
        .find(|aside| std::fs::symlink_metadata(aside).is_err())
        .filter(|aside| std::fs::rename(staging, aside).is_ok())
}

/// Moves a complete `staging` folder into place at `target`. An existing `target` is
/// swapped with it in one atomic `renameat2(RENAME_EXCHANGE)` and then removed, so at every
/// instant `target` is the old complete folder or the new one. Where the file system cannot
/// exchange, the old folder is moved aside first (a crash between the two renames leaves it
/// as `.<name>.tmp-<pid>.old`, which the next run of that folder puts back).
pub fn publish_dir(staging: &Path, target: &Path) -> Result<()> {
    if target.exists() {
        use nix::fcntl::{AT_FDCWD, RenameFlags, renameat2};
        match renameat2(
            AT_FDCWD,
            staging,
            AT_FDCWD,
            target,
            RenameFlags::RENAME_EXCHANGE,
        ) {
            Ok(()) => {
                // `staging` now holds the previous results
                let _ = std::fs::remove_dir_all(staging);
                return Ok(());
            }
            Err(nix::errno::Errno::EINVAL | nix::errno::Errno::ENOSYS) => {}
            Err(e) => {
                return Err(std::io::Error::from(e))
                    .with_context(|| format!("cannot move the results into {}", target.display()));
            }
        }
        let old = staging.with_extension("old");
        if old.exists() {
            let _ = std::fs::remove_dir_all(&old);
        }
        std::fs::rename(target, &old)
            .with_context(|| format!("cannot move the previous {} aside", target.display()))?;
        std::fs::rename(staging, target)
            .with_context(|| format!("cannot move the results into {}", target.display()))?;
        let _ = std::fs::remove_dir_all(&old);
        return Ok(());
    }
    std::fs::rename(staging, target)
        .with_context(|| format!("cannot move the results into {}", target.display()))
}

/// Creates `dir` and its parents.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))
}

/// A progress bar on a terminal, nothing otherwise.
pub fn progress(len: u64, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>10} [{bar:40}] {pos}/{len} {msg} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(what.to_string());
    bar
}

/// Default output folder for a name: `results/<name>`.
pub fn default_out(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from("results").join(name)
}
