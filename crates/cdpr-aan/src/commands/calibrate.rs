//! `calibrate`: the robot as built from one recorded session (docs/calibration.md).

use crate::manifest::{self, Started};
use crate::output::{OutputFolder, write_atomic};
use anyhow::{Context, Result, bail};
use cdpr_sim::calibration::{CalibrationReport, SensorSample, calibrate, parse_csv};
use cdpr_sim::robot_file::{RobotFile, RobotFileExt};
use clap::Args;
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `calibrate`.
#[derive(Args)]
pub struct CalibrateArgs {
    /// The session: a results folder holding `sensors.csv` (from `simulate` of a scenario
    /// with `[sensors] record = true`, such as `calibration`) or `session.mcap` (from
    /// `serve`: the encoders' lengths, the load cells and, where the robot sends one, its
    /// pose sensor's pose), or the file written by `plant --record FILE`.
    session: PathBuf,
    /// Output folder: the calibrated `robot.toml`, `calibration.json` and `report.md`.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The robot as drawn (a robot file). Default: the session folder's `robot.toml`.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Calibrate from the encoders alone, the body at X,Y,PHI (m, m, rad) in the first
    /// recorded period (a home fixture): the pose sensor's columns are ignored, and the
    /// poses of the session are estimated with the geometry (docs/calibration.md).
    #[arg(long, value_name = "X,Y,PHI", allow_hyphen_values = true)]
    start_pose: Option<String>,
    /// The encoders' step (m), to tell a fit that explains the lengths better than the
    /// encoders can measure them (a misfit the poses absorbed). Default: the session
    /// folder's scenario.toml `[sensors] encoder_resolution`, when it sets one.
    #[arg(long, value_name = "M")]
    encoder_resolution: Option<f64>,
}

/// A recorded session as calibrate reads it: the file, its samples and cable count.
struct Recording {
    file: PathBuf,
    cables: usize,
    samples: Vec<SensorSample>,
}

/// The session's samples: `sensors.csv` (a folder's, or the file named), else a folder's
/// `session.mcap`.
fn read_recording(session: &Path) -> Result<Recording> {
    let csv = if session.is_dir() {
        session.join("sensors.csv")
    } else {
        session.to_path_buf()
    };
    if csv.is_file() {
        let text = cdpr_sim::read_input(&csv, "sensors file")?;
        let (cables, samples) = parse_csv(&text, &csv.display().to_string())?;
        return Ok(Recording {
            file: csv,
            cables,
            samples,
        });
    }
    let mcap = session.join("session.mcap");
    if session.is_dir() && mcap.is_file() {
        let size = std::fs::metadata(&mcap)?.len();
        if size > cdpr_sim::MAX_INPUT_BYTES * 4 {
            bail!(
                "{} has {size} bytes, more than calibrate reads (1 GiB)",
                mcap.display()
            );
        }
        let bytes =
            std::fs::read(&mcap).with_context(|| format!("cannot read {}", mcap.display()))?;
        let read = cdpr_io::session_log::read_session_log(&bytes, &mcap.display().to_string())?;
        let (cables, samples) = samples_of_session(&read.periods);
        if samples.is_empty() {
            bail!(
                "{} holds no cable lengths: calibration needs a robot that sends its encoders' lengths (protocol flag LENGTHS)",
                mcap.display()
            );
        }
        return Ok(Recording {
            file: mcap,
            cables,
            samples,
        });
    }
    bail!(
        "{} has neither sensors.csv nor session.mcap: record the session with `serve` (session.mcap), a scenario whose [sensors] record = true (the built-in `calibration`), or plant --record FILE",
        session.display()
    )
}

/// The periods of a `serve` session with the robot's cable lengths, as calibration
/// samples: the lengths, the load cells of the same measurement, and the pose only where
/// it came from the robot's pose sensor (a pose estimated from the lengths is the drawn
/// geometry's own, never evidence of it).
fn samples_of_session(
    periods: &[cdpr_io::session_log::SessionPeriod],
) -> (usize, Vec<SensorSample>) {
    let mut cables = 0;
    let samples = periods
        .iter()
        .filter_map(|p| {
            let m = &p.measurement;
            let lengths = m.lengths.clone()?;
            cables = lengths.len();
            let pose = match (m.pose_measured, m.pose, m.twist) {
                (Some(true), Some(q), Some(v)) => Some((
                    cdpr_core::math::Pose::new(q[0], q[1], q[2]),
                    cdpr_core::math::Twist::new(v[0], v[1], v[2]),
                )),
                _ => None,
            };
            Some(SensorSample {
                t: m.t,
                pose,
                lengths,
                tensions: m.measured_tensions.clone(),
            })
        })
        .collect();
    (cables, samples)
}

/// The encoders' step of a session folder's scenario, if it sets one.
fn scenario_resolution(session: &Path) -> Option<f64> {
    let file = session.join("scenario.toml");
    let scenario = cdpr_sim::Scenario::resolve(file.to_str()?).ok()?;
    Some(scenario.sensors.encoder_resolution).filter(|r| *r > 0.0)
}

/// `cdpr-aan calibrate SESSION --out DIR`.
pub fn run(args: CalibrateArgs) -> Result<()> {
    // the output is never the session it reads, nor inside it; checked before any work
    crate::output::check_target(&args.out)?;
    crate::output::check_not_inside(&args.out, &args.session, "the session calibrate reads")?;
    let Recording {
        file: csv,
        cables,
        samples,
    } = read_recording(&args.session)?;
    let robot_path = match &args.robot {
        Some(p) => p.clone(),
        None => {
            let beside = csv.parent().unwrap_or(Path::new(".")).join("robot.toml");
            if !beside.is_file() {
                bail!(
                    "no robot.toml beside {}: name the robot as drawn with --robot FILE",
                    csv.display()
                );
            }
            beside
        }
    };
    let drawn = RobotFile::load(&robot_path).context("the robot as drawn")?;
    if cables != drawn.cables.len() {
        bail!(
            "{} records {cables} cables but the robot as drawn ({}) has {}",
            csv.display(),
            robot_path.display(),
            drawn.cables.len()
        );
    }
    let resolution = match args.encoder_resolution {
        Some(r) if !(r.is_finite() && (0.0..=0.01).contains(&r)) => {
            bail!("--encoder-resolution {r} is invalid: expected 0 to 0.01 m")
        }
        Some(r) => Some(r).filter(|r| *r > 0.0),
        None if args.session.is_dir() => scenario_resolution(&args.session),
        None => None,
    };
    let start = match &args.start_pose {
        Some(text) => Some(
            super::parse_triple(text, "--start-pose")
                .map(|[x, y, phi]| cdpr_core::math::Pose::new(x, y, phi))?,
        ),
        None => None,
    };
    if start.is_none() && !samples.iter().any(|s| s.pose.is_some()) {
        bail!(
            "{} has no pose-sensor readings: give the body's pose in the first period with --start-pose X,Y,PHI to calibrate from the lengths alone",
            csv.display()
        );
    }
    let started = Started::now();
    let (robot, report) = match start {
        Some(q) => cdpr_sim::self_calibration::calibrate_from_lengths(&drawn, &samples, q)?,
        None => calibrate(&drawn, &samples)?,
    };
    let mut report = report;
    if let Some(w) = resolution.and_then(|r| {
        cdpr_sim::calibration_checks::quantisation_warning(report.length_rms_after_m, r)
    }) {
        report.warnings.push(w);
    }
    let folder = OutputFolder::begin(&args.out)?;
    let dir = folder.path().to_path_buf();
    manifest::write_robot(&dir, &robot)?;
    write_atomic(
        &dir.join("calibration.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    let md = report_markdown(&report, &csv, &robot_path);
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    let mut extra = serde_json::Map::new();
    extra.insert("command".into(), json!("calibrate"));
    extra.insert("session".into(), json!(csv.display().to_string()));
    extra.insert(
        "robot_as_drawn".into(),
        json!(robot_path.display().to_string()),
    );
    manifest::write_study(&dir, &started, extra)?;
    folder.publish()?;
    print!("{}", summary_lines(&report));
    println!("wrote {}", args.out.display());
    Ok(())
}

fn summary_lines(r: &CalibrationReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "calibrated from {} periods ({} in the geometry fit, {} mass windows): length residual {:.3} mm -> {:.3} mm RMS",
        r.samples,
        r.fit_samples,
        r.mass_windows,
        r.length_rms_before_m * 1e3,
        r.length_rms_after_m * 1e3
    );
    let _ = writeln!(s, "{}", held_out_line(r));
    for e in &r.estimates {
        let (k, unit) = shown_unit(e);
        let _ = writeln!(
            s,
            "  {:<24} {:>10.3} {unit} (drawn {:.3}, change {:+.3}, standard error {:.3})",
            e.name,
            e.estimate * k,
            e.drawn * k,
            (e.estimate - e.drawn) * k,
            e.standard_error * k
        );
    }
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    s
}

fn report_markdown(r: &CalibrationReport, csv: &Path, robot: &Path) -> String {
    let mut s = format!(
        "# Calibration\n\nSession `{}`, robot as drawn `{}`. Estimates by nonlinear least squares (docs/calibration.md); standard errors of the linearised problem at the solution.\n\n| parameter | drawn | estimate | change | standard error |\n| --- | --- | --- | --- | --- |\n",
        csv.display(),
        robot.display()
    );
    for e in &r.estimates {
        let (k, unit) = shown_unit(e);
        let _ = writeln!(
            s,
            "| {} | {:.3} {unit} | {:.3} {unit} | {:+.3} {unit} | {:.3} {unit} |",
            e.name,
            e.drawn * k,
            e.estimate * k,
            (e.estimate - e.drawn) * k,
            e.standard_error * k
        );
    }
    let _ = write!(
        s,
        "\nLength residual (RMS): {:.3} mm with the drawings, {:.3} mm calibrated ({} periods).\nMomentum residual of the mass windows (RMS): {:.4} N s with the drawn mass, {:.4} N s calibrated ({} windows).\nSolver: {}.\n",
        r.length_rms_before_m * 1e3,
        r.length_rms_after_m * 1e3,
        r.fit_samples,
        r.impulse_rms_before_ns,
        r.impulse_rms_after_ns,
        r.mass_windows,
        r.solver
    );
    let _ = writeln!(s, "\n{}", held_out_line(r));
    if r.warnings.is_empty() {
        let _ = writeln!(
            s,
            "\nNo standard error exceeds 1 mm (1 % for the mass), the held-out periods agree with the fit, and the residuals look like noise (lag-one autocorrelation {:.2}). This says the model fits the recording; it cannot say that the model is the robot (docs/calibration.md).",
            r.validation.residual_autocorrelation
        );
    } else {
        s.push_str("\n## Warnings\n\n");
        for w in &r.warnings {
            let _ = writeln!(s, "- {w}");
        }
    }
    s.push_str("\nThe length offsets are not part of a robot file: correct each encoder's zero by its offset (the reported length minus the offset is the true length).\n");
    s
}

/// The held-out periods in one sentence.
fn held_out_line(r: &CalibrationReport) -> String {
    let v = &r.validation;
    let mut line = format!(
        "held out ({} periods, every fifth second): length residual {:.3} mm -> {:.3} mm RMS",
        v.held_out_samples,
        v.held_out_length_rms_before_m * 1e3,
        v.held_out_length_rms_after_m * 1e3
    );
    if let (Some(before), Some(after)) = (v.held_out_pose_rms_before_m, v.held_out_pose_rms_after_m)
    {
        let _ = write!(
            line,
            "; pose from the lengths against the pose sensor {:.3} mm -> {:.3} mm RMS",
            before * 1e3,
            after * 1e3
        );
    }
    line
}

/// The scale and unit an estimate is printed in: lengths in mm, the mass in kg.
fn shown_unit(e: &cdpr_sim::calibration::Estimate) -> (f64, &'static str) {
    if e.unit == "m" {
        (1e3, "mm")
    } else {
        (1.0, "kg")
    }
}
