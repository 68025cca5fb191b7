//! `workspace` and `sweep`: design tools.

use super::parse_triple;
use crate::manifest::{self, Started};
use crate::output::{OutputFolder, progress, write_atomic};
use crate::plot::{Chart, HeatMap, Series};
use anyhow::{Context, Result, bail};
use cdpr_core::controller::Controller;
use cdpr_core::math::Wrench;
use cdpr_sim::run::{RunOptions, initial_weights, robot_file};
use cdpr_sim::sweep::{ParamRange, SweepPoint, size, sweep as run_sweep};
use cdpr_sim::workspace::{MapSpec, map, path_margins};
use cdpr_sim::{Scenario, with_cables};
use clap::Args;
use std::fmt::Write;
use std::path::PathBuf;

/// Arguments of `workspace`.
#[derive(Args)]
pub struct WorkspaceArgs {
    /// Scenario whose robot, controller (for the command bound) and gait path are used.
    #[arg(long, default_value = "sim1", value_name = "SCENARIO")]
    scenario: String,
    /// Robot file instead of the scenario's robot.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// One orientation (rad) for the maps. Default 0.
    #[arg(
        long,
        value_name = "PHI",
        allow_hyphen_values = true,
        conflicts_with = "phi_range"
    )]
    phi: Option<f64>,
    /// A range of orientations A,B (rad): maps show the fraction of them that work.
    #[arg(long, value_name = "A,B", allow_hyphen_values = true)]
    phi_range: Option<String>,
    /// Orientations sampled in --phi-range.
    #[arg(long, default_value_t = 9, value_name = "N")]
    phi_samples: usize,
    /// Grid cells per axis over the frame (the anchors' bounding box).
    #[arg(long, default_value_t = 100, value_name = "N")]
    resolution: usize,
    /// Half-widths FX,FY,MZ (N, N, N m) of the command box; default: the controller's a priori
    /// bound of Remark 5. The cables must apply gravity plus any command in the box.
    #[arg(long, value_name = "FX,FY,MZ", allow_hyphen_values = true)]
    wrench_box: Option<String>,
    /// Output folder.
    #[arg(long, default_value = "results/workspace", value_name = "DIR")]
    out: PathBuf,
}

/// `cdpr-aan workspace`.
pub fn workspace(args: WorkspaceArgs) -> Result<()> {
    if !(4..=1000).contains(&args.resolution) {
        bail!(
            "--resolution {} is invalid: expected 4 to 1000 cells per axis",
            args.resolution
        );
    }
    let scenario = Scenario::resolve(&args.scenario)?;
    let file = match &args.robot {
        Some(p) => cdpr_sim::robot_file::RobotFile::load(p)?,
        None => robot_file(&scenario)?,
    };
    if !(2..=1000).contains(&args.phi_samples) {
        bail!(
            "--phi-samples {} is invalid: expected 2 to 1000 orientations",
            args.phi_samples
        );
    }
    let phis: Vec<f64> = match (&args.phi_range, args.phi) {
        (Some(r), _) => {
            let parts: Vec<&str> = r.split(',').collect();
            let (a, b) = match parts.as_slice() {
                [a, b] => (a.trim().parse::<f64>().ok(), b.trim().parse::<f64>().ok()),
                _ => (None, None),
            };
            let (Some(a), Some(b)) = (a, b) else {
                bail!("--phi-range `{r}` must be A,B in rad, e.g. -0.6,0.6")
            };
            if !(a.is_finite() && b.is_finite() && b >= a) {
                bail!("--phi-range `{r}` is invalid: expected finite A <= B (rad)");
            }
            (0..args.phi_samples)
                .map(|i| a + (b - a) * i as f64 / (args.phi_samples - 1) as f64)
                .collect()
        }
        (None, Some(p)) if p.is_finite() => vec![p],
        (None, Some(p)) => bail!("--phi {p} is not finite"),
        (None, None) => vec![0.0],
    };
    let controller =
        Controller::new(scenario.controller.config()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let half = match &args.wrench_box {
        Some(s) => {
            let b = Wrench::from(parse_triple(s, "--wrench-box")?);
            if b.iter().any(|v| *v < 0.0) {
                bail!("--wrench-box `{s}`: half-widths must be >= 0");
            }
            b
        }
        None => controller
            .command_bound()
            .unwrap_or_else(|| Wrench::new(200.0, 200.0, 1.2)),
    };
    let trajectory = scenario.trajectory()?;
    let started = Started::now();
    let folder = OutputFolder::begin(&args.out)?;
    let staged = folder.path().to_path_buf();
    let (m, margins) = with_cables!(file.cables.len(), N => {
        let robot = file.build::<N>()?;
        let spec = MapSpec::frame(&robot, args.resolution, phis.clone(), half);
        Ok::<_, cdpr_sim::SimError>((map(&robot, &spec), path_margins(&robot, &trajectory, &half, 600)))
    })?;
    let path: Vec<(f64, f64)> = (0..=600)
        .map(|i| {
            let p = trajectory
                .sample(trajectory.period() * i as f64 / 600.0)
                .pose;
            (p.x, p.y)
        })
        .collect();
    let anchors: Vec<(f64, f64)> = file
        .cables
        .iter()
        .map(|c| (c.anchor[0], c.anchor[1]))
        .collect();
    let frac = |v: &[f64]| v.iter().filter(|x| **x >= 1.0 - 1e-12).count() as f64 / v.len() as f64;
    let phi_text = if phis.len() == 1 {
        format!("phi = {} rad", phis[0])
    } else {
        format!("phi in [{}, {}] rad", phis[0], phis[phis.len() - 1])
    };
    HeatMap {
        title: format!("Wrench-closure workspace, {phi_text}"),
        xs: m.xs.clone(),
        ys: m.ys.clone(),
        values: m.closure.clone(),
        value_label: "closure fraction".into(),
        paths: vec![Series::new("gait path (shank CoM)", path.clone())],
    }
    .save(&staged, "closure")?;
    HeatMap {
        title: format!("Tension factor (0 at the closure boundary), {phi_text}"),
        xs: m.xs.clone(),
        ys: m.ys.clone(),
        values: m.tension_factor.clone(),
        value_label: "tension factor".into(),
        paths: vec![Series::new("gait path (shank CoM)", path.clone())],
    }
    .save(&staged, "tension_factor")?;
    HeatMap {
        title: format!("Controller-feasible workspace: share of the command box, {phi_text}"),
        xs: m.xs.clone(),
        ys: m.ys.clone(),
        values: m.feasible_scale.clone(),
        value_label: "feasible share".into(),
        paths: vec![Series::new("gait path (shank CoM)", path)],
    }
    .save(&staged, "feasible")?;
    let json = serde_json::json!({
        "robot": file.name,
        "phis_rad": phis,
        "resolution": args.resolution,
        "wrench_box_half_widths": [half.x, half.y, half.z],
        "wrench_box_source": if args.wrench_box.is_some() { "--wrench-box" } else { "controller a priori bound (Remark 5)" },
        "closure_area_fraction": frac(&m.closure),
        "fully_feasible_area_fraction": frac(&m.feasible_scale),
        "path": margins,
        "anchors": anchors,
        "map": m,
    });
    write_atomic(
        &staged.join("workspace.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    println!(
        "command box half-widths {:.1} N, {:.1} N, {:.3} N m ({})",
        half.x,
        half.y,
        half.z,
        if args.wrench_box.is_some() {
            "--wrench-box"
        } else {
            "Remark 5 bound"
        }
    );
    println!(
        "wrench-closure share of the frame: {:.1}%",
        100.0 * frac(&m.closure)
    );
    println!(
        "controller-feasible share of the frame: {:.1}%",
        100.0 * frac(&m.feasible_scale)
    );
    manifest::write_robot(&staged, &file)?;
    manifest::write_study(
        &staged,
        &started,
        serde_json::Map::from_iter([
            ("scenario".to_string(), serde_json::json!(scenario.name)),
            ("resolution".to_string(), serde_json::json!(args.resolution)),
            ("phis_rad".to_string(), serde_json::json!(phis)),
        ]),
    )?;
    folder.publish()?;
    let c = &margins.closure_margin;
    println!(
        "gait path: smallest closure margin {:.4} at t = {:.3} s, pose ({:.4}, {:.4}, {:.4})",
        c.value, c.t, c.pose[0], c.pose[1], c.pose[2]
    );
    let f = &margins.feasible_scale;
    println!(
        "gait path: smallest feasible share of the box {:.3} at t = {:.3} s, pose ({:.4}, {:.4}, {:.4})",
        f.value, f.t, f.pose[0], f.pose[1], f.pose[2]
    );
    println!(
        "maps and workspace.json in {} ({:.2} s)",
        args.out.display(),
        started.elapsed_s()
    );
    Ok(())
}

/// Arguments of `sweep`.
#[derive(Args)]
pub struct SweepArgs {
    /// Base scenario: built-in name or TOML file.
    scenario: String,
    /// KEY=START:STOP:COUNT for any numeric scenario key, e.g. subject.ability=0:1:11.
    /// Repeat for a grid.
    #[arg(long = "param", required = true, value_name = "KEY=START:STOP:COUNT")]
    params: Vec<String>,
    /// Run every point with both the AAN (10) and the PD-type (23) law.
    #[arg(long)]
    compare_law: bool,
    /// Gait cycles per run instead of the scenario's.
    #[arg(long, value_name = "N")]
    cycles: Option<u32>,
    /// Output folder (default results/sweep-<name>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// The metrics a sweep reports, with units: (column, label, getter).
type MetricColumn = (
    &'static str,
    &'static str,
    fn(&cdpr_sim::metrics::CycleMetrics) -> f64,
);

const METRICS: [MetricColumn; 6] = [
    ("effort_integral", "robot effort sum |tau0| dt (N s)", |m| {
        m.effort_integral
    }),
    (
        "nn_effort_integral",
        "network effort sum |f_hat| dt (N s)",
        |m| m.nn_effort_integral,
    ),
    (
        "subject_effort_integral",
        "subject effort sum |tau_s| dt (N s)",
        |m| m.subject_effort_integral,
    ),
    ("rms_position_error_m", "RMS position error (m)", |m| {
        m.rms_position_error_m
    }),
    ("max_position_error_m", "max position error (m)", |m| {
        m.max_position_error_m
    }),
    ("max_tension_n", "max tension (N)", |m| m.max_tension_n),
];

/// `cdpr-aan sweep`.
pub fn sweep(args: SweepArgs) -> Result<()> {
    let base = Scenario::resolve(&args.scenario)?;
    cdpr_sim::run::preflight(&base)?;
    let params: Vec<ParamRange> = args
        .params
        .iter()
        .map(|p| ParamRange::parse(p))
        .collect::<Result<_, _>>()?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::default_out(&format!("sweep-{}", base.name)));
    let reshapes = params
        .iter()
        .any(|p| p.key.starts_with("controller.neurons") || p.key.starts_with("controller.centre"));
    let w0 = if reshapes {
        None
    } else {
        Some(
            initial_weights(&base, base.controller.config().neurons(), 0)
                .context("initial weights of the base scenario")?,
        )
    };
    let options = RunOptions {
        cycles: args.cycles,
        initial_weights: w0,
    };
    let runs = size(&params, args.compare_law);
    if runs > super::MAX_RUNS {
        bail!(
            "the sweep has {} points, more than the {} allowed: use fewer values per --param",
            if runs == usize::MAX {
                "too many".to_string()
            } else {
                runs.to_string()
            },
            super::MAX_RUNS
        );
    }
    // validate the whole grid before running anything
    cdpr_sim::sweep::grid(&base, &params, args.compare_law)?;
    let target = out;
    let started = Started::now();
    let folder = OutputFolder::begin(&target)?;
    let out = folder.path().to_path_buf();
    let bar = progress(size(&params, args.compare_law) as u64, "sweep");
    let points = run_sweep(&base, &params, args.compare_law, &options, &|| bar.inc(1))?;
    bar.finish_and_clear();
    write_atomic(
        &out.join("sweep.csv"),
        sweep_csv(&params, &points).as_bytes(),
    )?;
    if params.len() == 1 {
        let key = &params[0].key;
        let laws: Vec<&str> = if args.compare_law {
            vec!["aan", "pd"]
        } else {
            vec![points[0].law.as_str()]
        };
        for (col, label, get) in METRICS {
            let mut chart = Chart::new(&format!("{label} against {key} (last cycle)"), key, label);
            for law in &laws {
                let pts = points
                    .iter()
                    .filter(|p| p.law == *law)
                    .filter_map(|p| p.result.as_ref().ok().map(|m| (p.values[0].1, get(m))))
                    .collect();
                chart = chart.line(
                    if *law == "aan" {
                        "AAN (10)"
                    } else {
                        "PD-type (23)"
                    },
                    pts,
                );
            }
            chart.save(&out, col)?;
        }
    }
    manifest::write_study_of(
        &out,
        &started,
        &base,
        args.cycles.unwrap_or(base.cycles),
        options.initial_weights.as_deref(),
        &[
            ("params", serde_json::json!(args.params)),
            ("compare_law", serde_json::json!(args.compare_law)),
        ],
    )?;
    if crate::output::interrupted() {
        drop(folder);
        bail!("interrupted: {} is unchanged", target.display());
    }
    folder.publish()?;
    let failed = points.iter().filter(|p| p.result.is_err()).count();
    print!("{}", sweep_csv(&params, &points));
    println!(
        "{} runs ({failed} failed) in {:.2} s; sweep.csv and plots in {}",
        points.len(),
        started.elapsed_s(),
        target.display()
    );
    Ok(())
}

fn sweep_csv(params: &[ParamRange], points: &[SweepPoint]) -> String {
    let mut s = String::new();
    for p in params {
        let _ = write!(s, "{},", p.key);
    }
    s.push_str("law,status");
    for (col, _, _) in METRICS {
        let _ = write!(s, ",{col}");
    }
    s.push_str(",min_tension_n,final_w_hat_norm,reason\n");
    for p in points {
        for (_, v) in &p.values {
            let _ = write!(s, "{v},");
        }
        match &p.result {
            Ok(m) => {
                let _ = write!(s, "{},ok", p.law);
                for (_, _, get) in METRICS {
                    let _ = write!(s, ",{}", get(m));
                }
                let _ = writeln!(s, ",{},{},", m.min_tension_n, m.final_w_hat_norm);
            }
            Err(e) => {
                let _ = write!(s, "{},failed", p.law);
                for _ in 0..METRICS.len() + 2 {
                    s.push(',');
                }
                let _ = writeln!(s, ",\"{}\"", e.replace('"', "'"));
            }
        }
    }
    s
}
