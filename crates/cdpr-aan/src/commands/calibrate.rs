//! `calibrate`: the robot as built from one recorded session (docs/calibration.md).

use crate::manifest::{self, Started};
use crate::output::{OutputFolder, write_atomic};
use anyhow::{Context, Result, bail};
use cdpr_sim::calibration::{CalibrationReport, calibrate, parse_csv};
use cdpr_sim::robot_file::{RobotFile, RobotFileExt};
use clap::Args;
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `calibrate`.
#[derive(Args)]
pub struct CalibrateArgs {
    /// The session: a results folder holding `sensors.csv` (from `simulate` of a scenario
    /// with `[sensors] record = true`, such as `calibration`), or the file written by
    /// `plant --record FILE`.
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
}

/// `cdpr-aan calibrate SESSION --out DIR`.
pub fn run(args: CalibrateArgs) -> Result<()> {
    // the output is never the session it reads, nor inside it; checked before any work
    crate::output::check_target(&args.out)?;
    let csv = if args.session.is_dir() {
        args.session.join("sensors.csv")
    } else {
        args.session.clone()
    };
    if !csv.is_file() {
        bail!(
            "{} has no sensors.csv: record the session with a scenario whose [sensors] record = true (the built-in `calibration`), or with plant --record FILE",
            args.session.display()
        );
    }
    crate::output::check_not_inside(&args.out, &args.session, "the session calibrate reads")?;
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
    let text = cdpr_sim::read_input(&csv, "sensors file")?;
    let (cables, samples) = parse_csv(&text, &csv.display().to_string())?;
    if cables != drawn.cables.len() {
        bail!(
            "{} records {cables} cables but the robot as drawn ({}) has {}",
            csv.display(),
            robot_path.display(),
            drawn.cables.len()
        );
    }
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
    if r.warnings.is_empty() {
        s.push_str("\nEvery parameter is observable from this excitation.\n");
    } else {
        s.push_str("\n## Warnings\n\n");
        for w in &r.warnings {
            let _ = writeln!(s, "- {w}");
        }
    }
    s.push_str("\nThe length offsets are not part of a robot file: correct each encoder's zero by its offset (the reported length minus the offset is the true length).\n");
    s
}

/// The scale and unit an estimate is printed in: lengths in mm, the mass in kg.
fn shown_unit(e: &cdpr_sim::calibration::Estimate) -> (f64, &'static str) {
    if e.unit == "m" {
        (1e3, "mm")
    } else {
        (1.0, "kg")
    }
}
