//! `progress`: a patient's sessions against date: `progress.csv` (one row a session), a
//! figure per measure with its least-squares trend and the trend's 95% interval, and
//! `progress.md` with the change per week.

use crate::commands::db::DbArgs;
use crate::manifest::{self, Started};
use crate::output::{OutputFolder, write_atomic};
use crate::plot::{Chart, Style};
use anyhow::{Result, bail};
use cdpr_store::{CycleRecord, Date, Session, Store};
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `progress`.
#[derive(Args)]
pub struct ProgressArgs {
    /// The patient.
    id: String,
    /// Output folder (default results/progress-<ID>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[command(flatten)]
    db: DbArgs,
}

/// The header of `progress.csv` (and of `patients export`'s `sessions.csv`).
pub const CSV_HEADER: &str = "session,date,day,law,scenario,complete,cycles,assistance_n_s,nn_share,rms_position_error_m,dead_zone_fraction,cycles_to_converge,trips,weights_norm";

/// One session as the progress report sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct ProgressRow {
    /// Session ID.
    pub session: i64,
    /// Date.
    pub date: String,
    /// Cycles run.
    pub cycles: u32,
    /// Control law.
    pub law: String,
    /// Scenario name.
    pub scenario: String,
    /// Whether every cycle ran.
    pub complete: bool,
    /// Mean over the cycles of the assistance beyond weight support (N s per cycle).
    pub assistance_n_s: f64,
    /// The network's share of the effort over the session, `sum |f_hat| dt / sum |tau0| dt`.
    pub nn_share: Option<f64>,
    /// RMS position error over the session (m).
    pub rms_position_error_m: f64,
    /// Fraction of the time with the position error inside the dead-zone tunnel.
    pub dead_zone_fraction: Option<f64>,
    /// Cycles to converge into the tunnel.
    pub cycles_to_converge: Option<u32>,
    /// Supervisor trips.
    pub trips: u32,
    /// `|W|_F` at the end.
    pub weights_norm: f64,
    /// The dead zone's width (m) the session's time in the dead zone and convergence were
    /// measured with (the patient's, when set: its summary's `convergence.tunnel_m`).
    pub dead_zone_m: f64,
}

fn opt<T: std::fmt::Debug>(v: Option<T>) -> String {
    v.map(|v| format!("{v:?}")).unwrap_or_default()
}

impl ProgressRow {
    /// The row of session `s` with its cycles.
    pub fn of(s: &Session, cycles: &[CycleRecord]) -> Self {
        let n = cycles.len().max(1) as f64;
        let effort: f64 = cycles.iter().map(|c| c.effort_n_s).sum();
        let nn: f64 = cycles.iter().map(|c| c.nn_effort_n_s).sum();
        let samples: f64 = cycles.iter().map(|c| c.samples as f64).sum();
        let sq: f64 = cycles
            .iter()
            .map(|c| c.rms_position_error_m.powi(2) * c.samples as f64)
            .sum();
        let duration: f64 = cycles.iter().map(|c| c.duration_s).sum();
        let dead_zone: Option<f64> = cycles.iter().map(|c| c.dead_zone_s).sum();
        Self {
            session: s.id,
            date: s.data.date.clone(),
            cycles: cycles.len() as u32,
            law: s.data.law.clone(),
            scenario: s.data.scenario_name.clone(),
            complete: s.data.complete,
            assistance_n_s: cycles.iter().map(|c| c.assistance_n_s).sum::<f64>() / n,
            nn_share: (effort > 0.0).then(|| nn / effort),
            rms_position_error_m: if samples > 0.0 {
                (sq / samples).sqrt()
            } else {
                f64::NAN
            },
            dead_zone_fraction: dead_zone.filter(|_| duration > 0.0).map(|d| d / duration),
            cycles_to_converge: s.data.cycles_to_converge,
            trips: s.data.trips,
            weights_norm: s.data.weights_norm,
            dead_zone_m: serde_json::from_str::<serde_json::Value>(&s.data.summary_json)
                .ok()
                .and_then(|v| v["convergence"]["tunnel_m"].as_f64())
                .unwrap_or(cdpr_sim::metrics::DEAD_ZONE_M),
        }
    }

    /// Days since `first`.
    pub fn day(&self, first: Date) -> f64 {
        Date::parse(&self.date).map_or(f64::NAN, |d| (d.days() - first.days()) as f64)
    }

    /// The CSV line with the day counted from `first`.
    pub fn csv_line_from(&self, first: Date) -> String {
        format!(
            "{},{},{},{},{},{},{},{:?},{},{:?},{},{},{},{:?}",
            self.session,
            self.date,
            self.day(first),
            self.law,
            self.scenario,
            self.complete,
            self.cycles,
            self.assistance_n_s,
            opt(self.nn_share),
            self.rms_position_error_m,
            opt(self.dead_zone_fraction),
            self.cycles_to_converge
                .map(|c| c.to_string())
                .unwrap_or_default(),
            self.trips,
            self.weights_norm
        )
    }
}

/// The rows of every session of patient `id`.
pub fn rows(store: &Store, id: &str) -> Result<Vec<ProgressRow>> {
    store
        .sessions(id)?
        .iter()
        .map(|s| Ok(ProgressRow::of(s, &store.cycles(s.id)?)))
        .collect()
}

/// A least-squares line `y = a + b x` and what its 95% interval needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trend {
    /// Intercept.
    pub a: f64,
    /// Slope (per day).
    pub b: f64,
    /// Points.
    pub n: usize,
    mean_x: f64,
    sxx: f64,
    /// Residual standard deviation.
    pub s: f64,
}

/// The 97.5% quantile of Student's t with `df` degrees of freedom (tabulated to 30, then
/// the Cornish-Fisher expansion, within 0.002 of the exact value).
pub fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => T[df - 1],
        _ => {
            let (z, d) = (1.959_964_f64, df as f64);
            z + (z.powi(3) + z) / (4.0 * d)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d)
        }
    }
}

impl Trend {
    /// The fit of the finite points; `None` with fewer than 3 or all at one `x`.
    pub fn fit(points: &[(f64, f64)]) -> Option<Self> {
        let p: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let n = p.len();
        if n < 3 {
            return None;
        }
        let mx = p.iter().map(|q| q.0).sum::<f64>() / n as f64;
        let my = p.iter().map(|q| q.1).sum::<f64>() / n as f64;
        let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
        if !(sxx > 0.0) {
            return None;
        }
        let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
        let b = sxy / sxx;
        let a = my - b * mx;
        let sse: f64 = p.iter().map(|q| (q.1 - a - b * q.0).powi(2)).sum();
        Some(Self {
            a,
            b,
            n,
            mean_x: mx,
            sxx,
            s: (sse / (n - 2) as f64).sqrt(),
        })
    }

    /// The line at `x`.
    pub fn at(&self, x: f64) -> f64 {
        self.a + self.b * x
    }

    /// Half the width of the 95% interval of the line (the mean response) at `x`.
    pub fn half_width(&self, x: f64) -> f64 {
        t975(self.n - 2)
            * self.s
            * (1.0 / self.n as f64 + (x - self.mean_x).powi(2) / self.sxx).sqrt()
    }

    /// The slope per week and the half width of its 95% interval.
    pub fn per_week(&self) -> (f64, f64) {
        (
            7.0 * self.b,
            7.0 * t975(self.n - 2) * self.s / self.sxx.sqrt(),
        )
    }
}

/// The fitted trend of a measure over the sessions: a least-squares line, or, where the
/// data are the decay of a positive quantity (every value above zero and the line falling),
/// an exponential (the line of `ln y`), which never goes below zero. Curve and band are
/// clipped to the quantity's range ([`Measure::range`]): a fraction's band stays in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fit {
    /// `y = a + b x`.
    Linear(Trend),
    /// `y = exp(a + b x)`.
    Exponential(Trend),
}

impl Fit {
    /// The fit of the finite points of a quantity in `range`; `None` with fewer than 3.
    pub fn of(points: &[(f64, f64)], range: (f64, f64)) -> Option<Self> {
        let line = Trend::fit(points)?;
        let finite = points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        let positive = finite.clone().all(|&(_, y)| y > 0.0);
        if range.0 >= 0.0 && line.b < 0.0 && positive {
            let logs: Vec<(f64, f64)> = finite.map(|&(x, y)| (x, y.ln())).collect();
            if let Some(t) = Trend::fit(&logs) {
                return Some(Self::Exponential(t));
            }
        }
        Some(Self::Linear(line))
    }

    /// The curve at `x`, within `range`.
    pub fn at(&self, x: f64, range: (f64, f64)) -> f64 {
        match self {
            Self::Linear(t) => t.at(x),
            Self::Exponential(t) => t.at(x).exp(),
        }
        .clamp(range.0, range.1)
    }

    /// The 95% interval of the curve (the mean response) at `x`, within `range`.
    pub fn band(&self, x: f64, range: (f64, f64)) -> (f64, f64) {
        let (t, exp) = match self {
            Self::Linear(t) => (t, false),
            Self::Exponential(t) => (t, true),
        };
        let (lo, hi) = (t.at(x) - t.half_width(x), t.at(x) + t.half_width(x));
        let (lo, hi) = if exp { (lo.exp(), hi.exp()) } else { (lo, hi) };
        (lo.clamp(range.0, range.1), hi.clamp(range.0, range.1))
    }

    /// The legend of the curve.
    pub fn label(&self, unit: &str) -> String {
        match self {
            Self::Linear(t) => {
                let (w, hw) = t.per_week();
                format!("linear trend {w:+.3} {unit}/week (+/- {hw:.3})")
            }
            Self::Exponential(t) => {
                let (w, hw) = t.per_week();
                format!(
                    "exponential trend x{:.3} a week ({:.3} to {:.3})",
                    w.exp(),
                    (w - hw).exp(),
                    (w + hw).exp()
                )
            }
        }
    }
}

/// One measure of the report: its name, file stem, unit, value of a row and the range of
/// the quantity (what its trend and band are clipped to).
struct Measure {
    title: &'static str,
    stem: &'static str,
    unit: &'static str,
    value: fn(&ProgressRow) -> Option<f64>,
    range: (f64, f64),
}

/// Sizes: zero or more.
const SIZE: (f64, f64) = (0.0, f64::INFINITY);

const MEASURES: [Measure; 6] = [
    Measure {
        title: "assistance beyond weight support, mean per cycle",
        stem: "progress_assistance",
        unit: "N s",
        value: |r| Some(r.assistance_n_s),
        range: SIZE,
    },
    Measure {
        title: "network share of the effort",
        stem: "progress_nn_share",
        unit: "",
        value: |r| r.nn_share,
        range: SIZE,
    },
    Measure {
        title: "RMS position error",
        stem: "progress_rms_error",
        unit: "m",
        value: |r| Some(r.rms_position_error_m),
        range: SIZE,
    },
    Measure {
        title: "time in the dead zone (position error within 0.05 m)",
        stem: "progress_dead_zone",
        unit: "fraction",
        value: |r| r.dead_zone_fraction,
        range: (0.0, 1.0),
    },
    Measure {
        title: "cycles to converge into the 0.05 m tunnel",
        stem: "progress_converge",
        unit: "cycles",
        value: |r| r.cycles_to_converge.map(f64::from),
        range: SIZE,
    },
    Measure {
        title: "supervisor trips",
        stem: "progress_trips",
        unit: "trips",
        value: |r| Some(f64::from(r.trips)),
        range: SIZE,
    },
];

/// The trend of one measure over `rows`, with the day of each row from `first`.
fn measure_points(rows: &[ProgressRow], first: Date, m: &Measure) -> Vec<(f64, f64)> {
    rows.iter()
        .map(|r| (r.day(first), (m.value)(r).unwrap_or(f64::NAN)))
        .collect()
}

/// The chart of one measure: the sessions as markers, the fitted trend ([`Fit`]) and its
/// 95% band as plain lines (a fitted curve has no sessions on it), the band clipped to the
/// quantity's range, and each day in `missing` (a session that never converged) a cross on
/// the axis with `missing_why` in the legend.
fn chart(
    title: &str,
    first: Date,
    label: &str,
    points: &[(f64, f64)],
    m: &Measure,
    missing: (&[f64], &str),
) -> Chart {
    let y_label = if m.unit.is_empty() {
        m.title.to_string()
    } else {
        format!("{} ({})", m.title, m.unit)
    };
    let mut c = Chart::new(title, &format!("day (from {first})"), &y_label)
        .y_from_zero()
        .styled(label, points.to_vec(), Style::Markers);
    for &day in missing.0 {
        c = c.failed(day, missing.1);
    }
    if let Some(fit) = Fit::of(points, m.range) {
        let xs: Vec<f64> = points
            .iter()
            .map(|p| p.0)
            .filter(|x| x.is_finite())
            .collect();
        let (lo, hi) = xs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let grid: Vec<f64> = (0..=40).map(|k| lo + (hi - lo) * k as f64 / 40.0).collect();
        let band: Vec<(f64, (f64, f64))> =
            grid.iter().map(|&x| (x, fit.band(x, m.range))).collect();
        c = c
            .styled(
                fit.label(m.unit),
                grid.iter().map(|&x| (x, fit.at(x, m.range))).collect(),
                Style::Line,
            )
            .styled(
                "95% interval of the trend (lower)",
                band.iter().map(|&(x, (l, _))| (x, l)).collect(),
                Style::Line,
            )
            .styled(
                "95% interval of the trend (upper)",
                band.iter().map(|&(x, (_, h))| (x, h)).collect(),
                Style::Line,
            );
    }
    c
}

/// Writes `progress.csv`, the figures and `progress.md` of `rows` into `dir`; `who` names
/// the patient in titles.
pub fn write_report(dir: &Path, who: &str, rows: &[ProgressRow]) -> Result<()> {
    let Some(first) = rows.iter().filter_map(|r| Date::parse(&r.date).ok()).min() else {
        bail!("patient {who} has no sessions: nothing to report");
    };
    let mut csv = format!("{CSV_HEADER}\n");
    for r in rows {
        csv.push_str(&r.csv_line_from(first));
        csv.push('\n');
    }
    write_atomic(&dir.join("progress.csv"), csv.as_bytes())?;
    // the dead zone the sessions were measured with: the patient's width, when set
    let mut widths: Vec<f64> = rows.iter().map(|r| r.dead_zone_m).collect();
    widths.sort_by(f64::total_cmp);
    widths.dedup();
    let width = match widths.as_slice() {
        [w] => format!("{} m", cdpr_core::math::Short(*w)),
        _ => "each session's dead-zone width".to_string(),
    };
    let titled = |t: &str| t.replace("0.05 m", &width);
    let mut md = format!(
        "# Progress of patient {who}\n\n{} sessions from {first} to {}. Each measure against the day of its session, with the least-squares trend and the 95% interval of the trend (Student's t, n - 2 degrees of freedom).\n\n| measure | first session | last session | trend per week (95% interval) |\n|---|---|---|---|\n",
        rows.len(),
        rows.last().map_or("", |r| r.date.as_str()),
    );
    for m in &MEASURES {
        let points = measure_points(rows, first, m);
        let fmt = |v: Option<f64>| {
            v.filter(|v| v.is_finite())
                .map_or("-".to_string(), |v| format!("{v:.4}"))
        };
        let trend = Trend::fit(&points).map_or("- (fewer than 3 sessions)".to_string(), |t| {
            let (w, hw) = t.per_week();
            format!("{w:+.4} ({:+.4} to {:+.4})", w - hw, w + hw)
        });
        let _ = writeln!(
            md,
            "| {} ({}) | {} | {} | {trend} |",
            titled(m.title),
            if m.unit.is_empty() { "share" } else { m.unit },
            fmt(rows.first().and_then(|r| (m.value)(r))),
            fmt(rows.last().and_then(|r| (m.value)(r))),
        );
        let not_converged: Vec<f64> = if m.stem == "progress_converge" {
            rows.iter()
                .filter(|r| r.cycles_to_converge.is_none())
                .map(|r| r.day(first))
                .collect()
        } else {
            Vec::new()
        };
        chart(
            &format!("patient {who}: {}", titled(m.title)),
            first,
            "sessions",
            &points,
            m,
            (&not_converged, "a session that never converged"),
        )
        .save(dir, m.stem)?;
    }
    md.push('\n');
    for m in &MEASURES {
        let _ = writeln!(md, "![{}]({}.png)\n", titled(m.title), m.stem);
    }
    md.push_str(&titled("One row a session in `progress.csv`: the mean over its cycles of the assistance beyond weight support (N s per cycle), the network's share of the effort, the RMS position error, the fraction of the time inside the 0.05 m dead-zone tunnel (the patient's dead-zone width when their therapist set one), the cycles to converge into it and the supervisor trips (docs/sessions.md).\n"));
    write_atomic(&dir.join("progress.md"), md.as_bytes())
}

/// Several progress series on one chart per measure, side by side (the recovery study).
pub fn comparison_figures(dir: &Path, series: &[(&str, &[ProgressRow])]) -> Result<()> {
    let Some(first) = series
        .iter()
        .flat_map(|(_, rows)| rows.iter())
        .filter_map(|r| Date::parse(&r.date).ok())
        .min()
    else {
        return Ok(());
    };
    for m in MEASURES.iter().take(3) {
        let y_label = if m.unit.is_empty() {
            m.title.to_string()
        } else {
            format!("{} ({})", m.title, m.unit)
        };
        let mut c = Chart::new(
            &format!("{} by law", m.title),
            &format!("day (from {first})"),
            &y_label,
        )
        .y_from_zero();
        for (label, rows) in series {
            let points = measure_points(rows, first, m);
            c = c.styled(*label, points.clone(), Style::Markers);
            if let Some(fit) = Fit::of(&points, m.range) {
                let xs: Vec<f64> = points.iter().map(|p| p.0).collect();
                let (lo, hi) = xs
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                        (a.min(x), b.max(x))
                    });
                let grid = (0..=40).map(|k| lo + (hi - lo) * k as f64 / 40.0);
                c = c.styled(
                    format!("{label} {}", fit.label(m.unit)),
                    grid.map(|x| (x, fit.at(x, m.range))).collect(),
                    Style::Line,
                );
            }
        }
        c.save(dir, &format!("{}_by_law", m.stem))?;
    }
    Ok(())
}

/// `cdpr-aan progress ID`.
pub fn progress(args: ProgressArgs) -> Result<()> {
    cdpr_store::check_patient_id(&args.id)?;
    let store = args.db.open_existing()?;
    store.patient(&args.id)?;
    let rows = rows(&store, &args.id)?;
    if rows.is_empty() {
        bail!(
            "patient {} has no sessions yet: nothing to report (record one with `simulate --patient {}` or `serve --patient {}`)",
            args.id,
            args.id,
            args.id
        );
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::output::default_out(&format!("progress-{}", args.id)));
    let started = Started::now();
    let folder = OutputFolder::begin(&out)?;
    write_report(folder.path(), &args.id, &rows)?;
    manifest::write_study(
        folder.path(),
        &started,
        serde_json::Map::from_iter([
            ("patient".to_string(), serde_json::json!(args.id)),
            ("sessions".to_string(), serde_json::json!(rows.len())),
        ]),
    )?;
    folder.publish_unless_interrupted()?;
    let (a, b) = (&rows[0], &rows[rows.len() - 1]);
    println!(
        "patient {}: {} sessions from {} to {}; assistance beyond weight support {:.3} -> {:.3} N s per cycle; RMS error {:.4} -> {:.4} m",
        args.id,
        rows.len(),
        a.date,
        b.date,
        a.assistance_n_s,
        b.assistance_n_s,
        a.rms_position_error_m,
        b.rms_position_error_m
    );
    println!("report in {}", out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trend_fits_a_line_and_its_interval_covers_the_noise() {
        // y = 2 - 0.5 x exactly: zero residual, zero width
        let p: Vec<(f64, f64)> = (0..6).map(|i| (i as f64, 2.0 - 0.5 * i as f64)).collect();
        let t = Trend::fit(&p).unwrap_or_else(|| panic!("no fit"));
        assert!((t.b + 0.5).abs() < 1e-12 && (t.a - 2.0).abs() < 1e-12);
        assert!(t.half_width(2.5) < 1e-12);
        // noisy: wider at the ends than in the middle
        let q = [(0.0, 1.0), (1.0, 3.0), (2.0, 2.0), (3.0, 5.0), (4.0, 4.0)];
        let t = Trend::fit(&q).unwrap_or_else(|| panic!("no fit"));
        assert!(t.half_width(0.0) > t.half_width(2.0));
        assert!(Trend::fit(&q[..2]).is_none());
        assert!((t975(10) - 2.228).abs() < 1e-9 && (t975(60) - 2.000).abs() < 2e-3);
    }

    /// The six resumed sessions of docs/sessions.md: a decay the straight line takes below
    /// zero within ten weeks; the exponential fit never does.
    #[test]
    fn a_decay_is_fitted_by_an_exponential_that_stays_above_zero() {
        let days = [0.0, 7.0, 14.0, 21.0, 28.0, 35.0];
        let assist = [3.145, 1.751, 0.972, 0.567, 0.327, 0.146];
        let points: Vec<(f64, f64)> = days.into_iter().zip(assist).collect();
        let line = Trend::fit(&points).map(|t| t.at(70.0));
        assert!(line.is_some_and(|y| y < 0.0), "{line:?}");
        let fit = Fit::of(&points, SIZE);
        assert!(matches!(fit, Some(Fit::Exponential(_))), "{fit:?}");
        for x in [0.0, 35.0, 70.0, 700.0] {
            let (lo, hi) = fit.map_or((-1.0, -1.0), |f| f.band(x, SIZE));
            let y = fit.map_or(-1.0, |f| f.at(x, SIZE));
            assert!(
                y > 0.0 && lo > 0.0 && lo <= y && y <= hi,
                "{x}: {lo} {y} {hi}"
            );
        }
        // a rising quantity keeps its straight line
        let rising: Vec<(f64, f64)> = days.iter().map(|&d| (d, 0.1 + 0.01 * d)).collect();
        assert!(matches!(Fit::of(&rising, SIZE), Some(Fit::Linear(_))));
    }

    /// A fraction's band stays within [0, 1], where the unclipped interval left it.
    #[test]
    fn a_fractions_band_is_clipped_to_its_range() {
        let points = [(0.0, 0.0), (1.0, 1.0), (2.0, 0.05), (3.0, 0.95), (4.0, 0.5)];
        let raw = Trend::fit(&points).map(|t| t.at(0.0) - t.half_width(0.0));
        assert!(raw.is_some_and(|lo| lo < 0.0), "{raw:?}");
        let fit = Fit::of(&points, (0.0, 1.0));
        for k in 0..=40 {
            let x = k as f64 * 0.1;
            let (lo, hi) = fit.map_or((-1.0, 2.0), |f| f.band(x, (0.0, 1.0)));
            assert!(
                (0.0..=1.0).contains(&lo) && (0.0..=1.0).contains(&hi),
                "{x}"
            );
        }
    }

    /// Sessions are markers, the fitted curve and its band plain lines.
    #[test]
    fn sessions_are_markers_and_trends_lines() {
        let first = Date::parse("2026-01-05").unwrap_or_else(|_| Date::today());
        let points: Vec<(f64, f64)> = (0..5).map(|k| (k as f64, 3.0 - 0.5 * k as f64)).collect();
        let c = chart("t", first, "sessions", &points, &MEASURES[0], (&[2.0], "x"));
        let styles: Vec<Option<Style>> = c.series.iter().map(|s| s.style).collect();
        assert_eq!(
            styles,
            [
                Some(Style::Markers),
                Some(Style::Line),
                Some(Style::Line),
                Some(Style::Line)
            ]
        );
    }
}
