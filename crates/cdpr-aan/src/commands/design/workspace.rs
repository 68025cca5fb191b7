//! `workspace`: maps of the wrench-closure and controller-feasible workspace.

#[allow(clippy::wildcard_imports)]
use super::*;

/// Arguments of `workspace`.
#[derive(Args)]
pub struct WorkspaceArgs {
    /// Scenario whose robot, controller (for the command bound) and gait path are used
    /// (default: sim1, the paper's robot, gains and gait).
    #[arg(long, value_name = "SCENARIO")]
    scenario: Option<String>,
    /// Robot file instead of the scenario's robot.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// The gait to draw and check: a CSV `t,x,y,phi` of one cycle (s, m, m, rad), as
    /// `[trajectory] kind = "csv"` reads it, instead of the scenario's trajectory.
    #[arg(long, value_name = "FILE")]
    gait: Option<PathBuf>,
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
    let scenario_name = args.scenario.as_deref().unwrap_or("sim1");
    let scenario = Scenario::resolve(scenario_name)?;
    let file = match &args.robot {
        Some(p) => {
            <cdpr_sim::robot_file::RobotFile as cdpr_sim::robot_file::RobotFileExt>::load(p)?
        }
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
            // the ends exactly as given: -0.7 + 0.9 * 8 / 8 is 0.19999999999999996, not 0.2
            let last = args.phi_samples - 1;
            (0..args.phi_samples)
                .map(|i| match i {
                    0 => a,
                    i if i == last => b,
                    i => a + (b - a) * i as f64 / last as f64,
                })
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
    let (trajectory, gait) = match &args.gait {
        Some(p) => (
            cdpr_sim::trajectory::Trajectory::Spline(
                cdpr_sim::trajectory::SplineTrajectory::from_csv(p)?,
            ),
            format!("gait {}", p.display()),
        ),
        None => (
            scenario.trajectory()?,
            match &args.scenario {
                Some(name) => format!("gait of scenario {name}"),
                None => "the paper's gait (sim1)".to_string(),
            },
        ),
    };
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
    let path_label = format!("shank CoM path, {gait}");
    let short = |v: f64| cdpr_core::math::Short(v).to_string();
    let phi_text = if phis.len() == 1 {
        format!("phi = {} rad", short(phis[0]))
    } else {
        format!(
            "phi in [{}, {}] rad",
            short(phis[0]),
            short(phis[phis.len() - 1])
        )
    };
    HeatMap {
        title: format!("Wrench-closure workspace, {phi_text}"),
        xs: m.xs.clone(),
        ys: m.ys.clone(),
        values: m.closure.clone(),
        value_label: "closure fraction".into(),
        paths: vec![Series::new(path_label.clone(), path.clone())],
    }
    .save(&staged, "closure")?;
    HeatMap {
        title: format!("Tension factor (0 at the closure boundary), {phi_text}"),
        xs: m.xs.clone(),
        ys: m.ys.clone(),
        values: m.tension_factor.clone(),
        value_label: "tension factor".into(),
        paths: vec![Series::new(path_label.clone(), path.clone())],
    }
    .save(&staged, "tension_factor")?;
    HeatMap {
        title: format!("Controller-feasible workspace: share of the command box, {phi_text}"),
        xs: m.xs.clone(),
        ys: m.ys.clone(),
        values: m.feasible_scale.clone(),
        value_label: "share of the command box held (colours: the map's range)".into(),
        paths: vec![Series::new(path_label, path)],
    }
    .save(&staged, "feasible")?;
    let json = serde_json::json!({
        "robot": file.name,
        "gait": gait,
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
    if args.robot.is_some() && args.scenario.is_none() && args.gait.is_none() {
        println!(
            "gait drawn: the paper's (scenario sim1), not yours: give --gait walk.csv (t,x,y,phi of one cycle) or --scenario my-run.toml"
        );
    } else {
        println!("gait drawn: {gait}");
    }
    println!(
        "command box half-widths {:.1} N, {:.1} N, {:.3} N m ({})",
        half.x,
        half.y,
        half.z,
        if args.wrench_box.is_some() {
            "--wrench-box".to_string()
        } else {
            format!("the a-priori bound of Remark 5 for the gains of {scenario_name}")
        }
    );
    println!(
        "wrench-closure share of the frame: {:.1}%",
        100.0 * frac(&m.closure)
    );
    let feasible = frac(&m.feasible_scale);
    println!(
        "controller-feasible share of the frame: {:.1}%",
        100.0 * feasible
    );
    if feasible == 0.0 {
        println!(
            "{}",
            infeasible_box_hint(
                &m.feasible_scale,
                &half,
                args.wrench_box.is_none(),
                file.tension_max
            )
        );
    }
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

/// Why no cell of the map holds the whole command box, in one line: what the box is, the
/// tension limit, the best share reached, and what to change (a box that is held somewhere).
pub(super) fn infeasible_box_hint(
    shares: &[f64],
    half: &Wrench,
    from_bound: bool,
    tension_max: f64,
) -> String {
    let best = shares
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let what = if from_bound {
        format!(
            "the box is the controller's a-priori bound of Remark 5 ({:.1} N, {:.1} N, {:.1} N m), its worst case, not what a session commands",
            half.x, half.y, half.z
        )
    } else {
        "the --wrench-box given".to_string()
    };
    let smaller = if best > 0.0 {
        let s = |v: f64| cdpr_core::math::Short(v * best * 0.999).to_string();
        format!(
            "; cells hold at most {:.1}% of it with tension_max = {} N: give --wrench-box FX,FY,MZ with what your runs command (at most {},{},{} is held somewhere) or raise tension_max in the robot file",
            100.0 * best,
            cdpr_core::math::Short(tension_max),
            s(half.x),
            s(half.y),
            s(half.z)
        )
    } else {
        format!(
            "; no cell holds any of it with tension_max = {} N (gravity alone is beyond the cables): raise tension_max in the robot file or move the anchors",
            cdpr_core::math::Short(tension_max)
        )
    };
    format!("why 0%: no cell can apply gravity plus every command in the box: {what}{smaller}")
}
