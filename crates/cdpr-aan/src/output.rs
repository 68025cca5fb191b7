//! Files of a run: `timeseries.csv` written while the run goes (flat memory), the buffers
//! the figures need, atomic writes, and the progress bar.

use anyhow::{Context, Result};
use cdpr_sim::SimError;
use cdpr_sim::metrics::CycleMetrics;
use cdpr_sim::robot_file::MAX_CABLES;
use cdpr_sim::run::{Observer, RunInfo, SampleView};
use indicatif::{ProgressBar, ProgressStyle};
use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};

/// Writes `contents` to `path` atomically: a temporary name in the same folder, then rename,
/// so an interrupted run never leaves a truncated file.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("out")
    ));
    std::fs::write(&tmp, contents).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))?;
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

/// Exclusive right to write one results folder, held for a run: a lock file
/// `.<name>.lock` beside the folder with the writer's process id. A second writer is refused
/// with a sentence; a lock left by a process that no longer runs (killed) is taken over.
/// Dropping it removes the lock and any staging folder not published.
#[derive(Debug)]
pub struct OutputFolder {
    target: PathBuf,
    lock: PathBuf,
    staging: Option<PathBuf>,
}

impl OutputFolder {
    /// Locks `target` and makes a fresh staging folder to write into.
    pub fn begin(target: &Path) -> Result<Self> {
        let (name, parent) = name_and_parent(target)?;
        if std::fs::symlink_metadata(target).is_ok_and(|m| m.file_type().is_symlink()) {
            anyhow::bail!(
                "{} is a symbolic link: give the real folder (results are never written through a link)",
                target.display()
            );
        }
        let lock = parent.join(format!(".{name}.lock"));
        for attempt in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&lock)
            {
                Ok(mut f) => {
                    let _ = writeln!(f, "{}", std::process::id());
                    break;
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt == 0 => {
                    let owner = std::fs::read_to_string(&lock)
                        .ok()
                        .and_then(|t| t.trim().parse::<i32>().ok());
                    let alive = owner.is_some_and(|pid| {
                        nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None).is_ok()
                    });
                    if alive {
                        anyhow::bail!(
                            "another cdpr-aan (process {}) is writing {}: wait for it, or give another --out",
                            owner.unwrap_or_default(),
                            target.display()
                        );
                    }
                    // the writer is gone (killed): its lock is stale
                    let _ = std::fs::remove_file(&lock);
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("cannot lock {}", target.display()));
                }
            }
        }
        // staging folders of killed runs, now that nobody else writes here; a previous
        // folder left aside by a crash mid-publish goes back in place first
        if let Ok(entries) = std::fs::read_dir(&parent) {
            let prefix = format!(".{name}.tmp-");
            for e in entries.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.starts_with(&prefix) {
                    if n.ends_with(".old") && !target.exists() {
                        let _ = std::fs::rename(e.path(), target);
                    } else {
                        let _ = std::fs::remove_dir_all(e.path());
                    }
                }
            }
        }
        let mut folder = Self {
            target: target.to_path_buf(),
            lock,
            staging: None,
        };
        folder.staging = Some(staging_dir(target)?);
        Ok(folder)
    }

    /// The staging folder to write every file into.
    pub fn path(&self) -> &Path {
        self.staging.as_deref().unwrap_or(&self.target)
    }

    /// Moves the complete staging folder into place (the old folder, if any, is replaced
    /// in one rename after being moved aside).
    pub fn publish(mut self) -> Result<()> {
        if let Some(staging) = self.staging.take() {
            publish_dir(&staging, &self.target)?;
        }
        Ok(())
    }
}

impl Drop for OutputFolder {
    fn drop(&mut self) {
        if let Some(staging) = self.staging.take() {
            let _ = std::fs::remove_dir_all(staging);
        }
        let _ = std::fs::remove_file(&self.lock);
    }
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

/// One sample kept for figures.
#[derive(Clone, Copy, Debug, Default)]
pub struct Kept {
    /// Time (s).
    pub t: f64,
    /// True pose.
    pub pose: [f64; 3],
    /// Desired pose.
    pub desired: [f64; 3],
    /// `|e|`, `|r|`.
    pub e_norm: f64,
    /// `|r|`.
    pub r_norm: f64,
    /// `|tau0|` (N).
    pub tau0_norm: f64,
    /// Tensions (N).
    pub tensions: [f64; MAX_CABLES],
    /// Number of cables in `tensions`.
    pub cables: usize,
    /// `f_hat` (N, N, N m).
    pub f_hat: [f64; 3],
    /// `|W|_F`.
    pub w_norm: f64,
}

/// Records a run: CSV as it goes, the last cycle in full and the whole run decimated.
pub struct Recorder {
    csv: Option<BufWriter<File>>,
    csv_path: PathBuf,
    /// Samples of the cycle in progress (at the end: the last cycle).
    pub last_cycle: Vec<Kept>,
    /// The previous complete cycle (in case the last is partial).
    pub previous_cycle: Vec<Kept>,
    /// Every `stride`-th sample of the whole run.
    pub decimated: Vec<Kept>,
    stride: u64,
    count: u64,
    current_cycle: u32,
    bar: ProgressBar,
    cables: usize,
}

impl Recorder {
    /// A recorder writing `timeseries.csv` into `dir` (or no CSV when `dir` is `None`).
    pub fn new(dir: Option<&Path>, bar: ProgressBar) -> Result<Self> {
        let csv_path = dir.map(|d| d.join("timeseries.csv")).unwrap_or_default();
        let csv = match dir {
            Some(_) => Some(BufWriter::with_capacity(
                1 << 16,
                File::create(&csv_path)
                    .with_context(|| format!("cannot create {}", csv_path.display()))?,
            )),
            None => None,
        };
        Ok(Self {
            csv,
            csv_path,
            last_cycle: Vec::new(),
            previous_cycle: Vec::new(),
            decimated: Vec::new(),
            stride: 1,
            count: 0,
            current_cycle: 1,
            bar,
            cables: 4,
        })
    }

    /// Flushes the CSV and finishes the progress bar.
    pub fn finish(&mut self) -> Result<()> {
        self.bar.finish_and_clear();
        if let Some(w) = self.csv.as_mut() {
            w.flush()
                .with_context(|| format!("cannot write {}", self.csv_path.display()))?;
        }
        Ok(())
    }

    /// The last complete cycle if the last one is short, else the last.
    pub fn figure_cycle(&self) -> &[Kept] {
        if self.last_cycle.len() * 2 < self.previous_cycle.len() {
            &self.previous_cycle
        } else {
            &self.last_cycle
        }
    }
}

fn io(e: std::io::Error) -> SimError {
    SimError::Output(format!("cannot write timeseries.csv: {e}"))
}

impl Observer for Recorder {
    fn begin(&mut self, info: &RunInfo) -> Result<(), SimError> {
        self.cables = info.cables;
        self.stride = (info.total_steps / 4000).max(1);
        self.bar.set_length(info.total_steps);
        self.bar.set_message(info.name.clone());
        let per_cycle = (info.period / info.dt).round() as usize + 1;
        self.last_cycle.reserve(per_cycle);
        self.previous_cycle.reserve(per_cycle);
        if let Some(w) = self.csv.as_mut() {
            let mut header = String::from(
                "t,x,y,phi,x_d,y_d,phi_d,tau0_x,tau0_y,tau0_phi,fhat_x,fhat_y,fhat_phi",
            );
            for i in 1..=info.cables {
                header.push_str(&format!(",tension_{i}"));
            }
            header
                .push_str(",w_hat_norm,subject_x,subject_y,subject_phi,e_norm,r_norm,supervisor\n");
            w.write_all(header.as_bytes()).map_err(io)?;
        }
        Ok(())
    }

    fn sample(&mut self, s: &SampleView<'_>) -> Result<(), SimError> {
        if interrupted() {
            return Err(SimError::Output("interrupted (Ctrl-C)".into()));
        }
        let c = s.control;
        let (p, d) = (s.state.pose, s.desired.pose);
        if let Some(w) = self.csv.as_mut() {
            write!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                s.t,
                p.x,
                p.y,
                p.z,
                d.x,
                d.y,
                d.z,
                c.tau0.x,
                c.tau0.y,
                c.tau0.z,
                c.f_hat.x,
                c.f_hat.y,
                c.f_hat.z
            )
            .map_err(io)?;
            for t in s.tensions {
                write!(w, ",{t}").map_err(io)?;
            }
            writeln!(
                w,
                ",{},{},{},{},{},{},{}",
                c.weight_norm,
                s.subject.x,
                s.subject.y,
                s.subject.z,
                (p - d).norm(),
                c.filtered_error.norm(),
                s.supervisor.name()
            )
            .map_err(io)?;
        }
        if s.cycle != self.current_cycle {
            self.current_cycle = s.cycle;
            std::mem::swap(&mut self.previous_cycle, &mut self.last_cycle);
            self.last_cycle.clear();
        }
        let kept = Kept {
            t: s.t,
            pose: p.into(),
            desired: d.into(),
            e_norm: (p - d).norm(),
            r_norm: c.filtered_error.norm(),
            tau0_norm: c.tau0.norm(),
            tensions: core::array::from_fn(|i| s.tensions.get(i).copied().unwrap_or(f64::NAN)),
            cables: s.tensions.len(),
            f_hat: c.f_hat.into(),
            w_norm: c.weight_norm,
        };
        if self.count % self.stride == 0 {
            self.decimated.push(kept);
        }
        self.last_cycle.push(kept);
        self.count += 1;
        if self.count % 1000 == 0 {
            self.bar.set_position(self.count);
        }
        Ok(())
    }

    fn cycle_done(&mut self, _m: &CycleMetrics) {}
}
