//! The time series of a run: `timeseries.csv` (or `.csv.gz`) written while the run goes,
//! with the schema of [`cdpr_sim::timeseries`] (shared with the Python package);
//! and the samples the figures need, decimated so memory is bounded whatever the run's length.

use cdpr_sim::SimError;
use cdpr_sim::metrics::CycleMetrics;
use cdpr_sim::robot_file::MAX_CABLES;
use cdpr_sim::run::{Observer, RunInfo, SampleView};
use indicatif::ProgressBar;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub use cdpr_sim::timeseries::{self, FORMAT as TIMESERIES_FORMAT};

/// Most samples of one cycle kept for the figures: longer cycles are decimated to this.
pub const MAX_FIGURE_SAMPLES: usize = 20_000;

/// Samples of the whole run kept for the whole-run figures.
const RUN_FIGURE_SAMPLES: u64 = 4000;

/// How a run records its time series.
#[derive(Clone, Copy, Debug)]
pub struct RecordOptions {
    /// Write the time series (false: `--summary-only`).
    pub timeseries: bool,
    /// Keep samples for the figures (false: `--summary-only`).
    pub figures: bool,
    /// Write every K-th sample (`--record-every K`, K >= 1); figures and metrics still see
    /// every sample.
    pub every: u64,
    /// Write `timeseries.csv.gz` (`--compress`).
    pub compress: bool,
    /// The dead zone's width (m) the run's convergence and time in the dead zone are
    /// measured with: [`cdpr_sim::metrics::DEAD_ZONE_M`], or a patient's width.
    pub dead_zone_m: f64,
}

impl RecordOptions {
    /// Only the summary: no time series, no figure samples.
    pub const SUMMARY_ONLY: Self = Self {
        timeseries: false,
        figures: false,
        every: 1,
        compress: false,
        dead_zone_m: cdpr_sim::metrics::DEAD_ZONE_M,
    };

    /// Everything, every sample, uncompressed.
    pub const FULL: Self = Self {
        timeseries: true,
        figures: true,
        every: 1,
        compress: false,
        dead_zone_m: cdpr_sim::metrics::DEAD_ZONE_M,
    };

    /// The time-series file name these options write.
    pub fn file_name(&self) -> &'static str {
        if self.compress {
            "timeseries.csv.gz"
        } else {
            "timeseries.csv"
        }
    }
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
    /// `|e_p| = |(e_x, e_y)|` (m).
    pub e_p: f64,
    /// `|r|`.
    pub r_norm: f64,
    /// `|tau0|` (N).
    pub tau0_norm: f64,
    /// Commanded tensions (N).
    pub tensions: [f64; MAX_CABLES],
    /// Number of cables in `tensions`.
    pub cables: usize,
    /// `f_hat` (N, N, N m).
    pub f_hat: [f64; 3],
    /// `|W|_F`.
    pub w_norm: f64,
}

enum Sink {
    Plain(BufWriter<File>),
    Gzip(flate2::write::GzEncoder<BufWriter<File>>),
}

impl Sink {
    fn writer(&mut self) -> &mut dyn Write {
        match self {
            Sink::Plain(w) => w,
            Sink::Gzip(w) => w,
        }
    }

    fn finish(self) -> std::io::Result<()> {
        match self {
            Sink::Plain(mut w) => w.flush(),
            Sink::Gzip(w) => w.finish()?.flush(),
        }
    }
}

/// Records a run: the time series as it goes, and for the figures the last two cycles and
/// the whole run, each decimated to a fixed number of samples (memory is bounded by
/// [`MAX_FIGURE_SAMPLES`], not by the run's length).
pub struct Recorder {
    sink: Option<Sink>,
    path: PathBuf,
    options: RecordOptions,
    /// Samples of the cycle in progress (at the end: the last cycle).
    pub last_cycle: Vec<Kept>,
    /// The previous complete cycle (in case the last is partial).
    pub previous_cycle: Vec<Kept>,
    /// The first cycle (kept when the second starts).
    pub first_cycle: Vec<Kept>,
    /// Every `stride`-th sample of the whole run.
    pub decimated: Vec<Kept>,
    /// Per cycle, the time (s) with the position error inside the dead-zone tunnel
    /// ([`RecordOptions::dead_zone_m`]): the session store's "time in the dead zone".
    pub dead_zone_s: Vec<f64>,
    /// Largest `|W|_F` of any sample (of the W that made its f_hat) or cycle end.
    pub max_w_norm: f64,
    /// Largest `|tau0|` per axis of any sample (N, N, N m).
    pub max_tau0: [f64; 3],
    dt: f64,
    run_stride: u64,
    cycle_stride: u64,
    count: u64,
    in_cycle: u64,
    current_cycle: u32,
    bar: ProgressBar,
    values: Vec<f64>,
}

impl Recorder {
    /// A recorder writing into `dir` as `options` say.
    pub fn new(dir: &Path, options: RecordOptions, bar: ProgressBar) -> anyhow::Result<Self> {
        use anyhow::Context;
        let path = dir.join(options.file_name());
        let sink = if options.timeseries {
            let file = BufWriter::with_capacity(
                1 << 16,
                File::create(&path).with_context(|| format!("cannot create {}", path.display()))?,
            );
            Some(if options.compress {
                Sink::Gzip(flate2::write::GzEncoder::new(
                    file,
                    flate2::Compression::fast(),
                ))
            } else {
                Sink::Plain(file)
            })
        } else {
            None
        };
        Ok(Self {
            sink,
            path,
            options: RecordOptions {
                every: options.every.max(1),
                ..options
            },
            last_cycle: Vec::new(),
            previous_cycle: Vec::new(),
            first_cycle: Vec::new(),
            decimated: Vec::new(),
            dead_zone_s: Vec::new(),
            max_w_norm: 0.0,
            max_tau0: [0.0; 3],
            dt: 0.0,
            run_stride: 1,
            cycle_stride: 1,
            count: 0,
            in_cycle: 0,
            current_cycle: 1,
            bar,
            values: Vec::new(),
        })
    }

    /// Completes the time-series file and finishes the progress bar.
    pub fn finish(&mut self) -> anyhow::Result<()> {
        self.bar.finish_and_clear();
        if let Some(sink) = self.sink.take() {
            sink.finish()
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", self.path.display()))?;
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

    fn io(&self, e: std::io::Error) -> SimError {
        SimError::Output(format!("cannot write {}: {e}", self.path.display()))
    }
}

fn write_row(w: &mut dyn Write, s: &SampleView<'_>, values: &mut Vec<f64>) -> std::io::Result<()> {
    timeseries::values(s, values);
    // `{}` of an f64 is its shortest round-trip form (and `1` for 1.0)
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        write!(w, "{v}")?;
    }
    writeln!(w, ",{}", s.supervisor.name())
}

impl Observer for Recorder {
    fn begin(&mut self, info: &RunInfo) -> Result<(), SimError> {
        self.run_stride = (info.total_steps / RUN_FIGURE_SAMPLES).max(1);
        self.dt = info.dt;
        self.dead_zone_s = Vec::with_capacity(info.cycles as usize + 1);
        let per_cycle = (info.period / info.dt).round() as u64 + 1;
        self.cycle_stride = per_cycle.div_ceil(MAX_FIGURE_SAMPLES as u64).max(1);
        self.bar.set_length(info.total_steps);
        self.bar.set_message(info.name.clone());
        if self.options.figures {
            let kept = (per_cycle / self.cycle_stride + 1) as usize;
            self.last_cycle.reserve(kept);
            self.previous_cycle.reserve(kept);
        }
        if let Some(sink) = self.sink.as_mut() {
            let header: Vec<String> = timeseries::columns(info.cables)
                .into_iter()
                .map(|c| c.name)
                .collect();
            let result = writeln!(sink.writer(), "{}", header.join(","));
            result.map_err(|e| self.io(e))?;
        }
        Ok(())
    }

    fn sample(&mut self, s: &SampleView<'_>) -> Result<(), SimError> {
        if crate::output::interrupted() {
            return Err(SimError::Output("interrupted (Ctrl-C)".into()));
        }
        if let Some(sink) = self.sink.as_mut()
            && self.count % self.options.every == 0
        {
            let result = write_row(sink.writer(), s, &mut self.values);
            result.map_err(|e| self.io(e))?;
        }
        let cycle = (s.cycle as usize).saturating_sub(1);
        if self.dead_zone_s.len() <= cycle {
            self.dead_zone_s.resize(cycle + 1, 0.0);
        }
        if (s.state.pose - s.desired.pose).xy().norm() <= self.options.dead_zone_m {
            self.dead_zone_s[cycle] += self.dt;
        }
        self.max_w_norm = self.max_w_norm.max(s.control.weight_norm);
        for (m, v) in self.max_tau0.iter_mut().zip(s.control.tau0.iter()) {
            *m = m.max(v.abs());
        }
        if s.cycle != self.current_cycle {
            if self.current_cycle == 1 {
                self.first_cycle = self.last_cycle.clone();
            }
            self.current_cycle = s.cycle;
            self.in_cycle = 0;
            std::mem::swap(&mut self.previous_cycle, &mut self.last_cycle);
            self.last_cycle.clear();
        }
        let keep_cycle = self.options.figures && self.in_cycle % self.cycle_stride == 0;
        let keep_run = self.options.figures && self.count % self.run_stride == 0;
        if keep_cycle || keep_run {
            let c = s.control;
            let (p, d) = (s.state.pose, s.desired.pose);
            let kept = Kept {
                t: s.t,
                pose: p.into(),
                desired: d.into(),
                e_p: (p - d).xy().norm(),
                r_norm: c.filtered_error.norm(),
                tau0_norm: c.tau0.norm(),
                tensions: core::array::from_fn(|i| s.tensions.get(i).copied().unwrap_or(f64::NAN)),
                cables: s.tensions.len(),
                f_hat: c.f_hat.into(),
                w_norm: c.weight_norm,
            };
            if keep_run {
                self.decimated.push(kept);
            }
            if keep_cycle {
                self.last_cycle.push(kept);
            }
        }
        self.count += 1;
        self.in_cycle += 1;
        if self.count % 1000 == 0 {
            self.bar.set_position(self.count);
        }
        Ok(())
    }

    fn cycle_done(&mut self, m: &CycleMetrics) {
        self.max_w_norm = self.max_w_norm.max(m.final_w_hat_norm);
    }
}
