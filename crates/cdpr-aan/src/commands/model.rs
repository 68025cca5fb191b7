//! `robot`, `kinematics`, `tensions`: the model on its own.

use super::parse_triple;
use anyhow::{Context, Result, bail};
use cdpr_core::prelude::*;
use cdpr_core::tension::{TensionError, wrench_closure_margin};
use cdpr_sim::robot_file::{RobotFile, RobotFileExt};
use cdpr_sim::with_cables;
use clap::Args;
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `robot`.
#[derive(Args)]
pub struct RobotArgs {
    /// Robot file to check and print instead of the built-in paper robot.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
}

/// Arguments of `kinematics`.
#[derive(Args)]
pub struct KinematicsArgs {
    /// Pose X,Y,PHI of the body origin (m, m, rad), e.g. 0.23,0.37,0.31.
    #[arg(long, value_name = "X,Y,PHI", allow_hyphen_values = true)]
    pose: String,
    /// Robot file (TOML, see `cdpr-aan robot`); default: the paper's robot.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Print JSON (keys: pose, lengths, jacobian, null_vector, wrench_closure).
    #[arg(long)]
    json: bool,
}

/// `--method`: a [`TensionMethod`] by its name.
fn parse_method(name: &str) -> Result<TensionMethod, String> {
    TensionMethod::from_name(name).ok_or_else(|| {
        format!("`{name}` is not a method: \"paper\" (eq. (9), clamped) or \"bounded\" (exact limits, least norm)")
    })
}

/// Arguments of `tensions`.
#[derive(Args)]
pub struct TensionsArgs {
    /// Pose X,Y,PHI (m, m, rad).
    #[arg(long, value_name = "X,Y,PHI", allow_hyphen_values = true)]
    pose: String,
    /// Wrench FX,FY,MZ the cables must apply to the body (N, N, N m); holding the 6 kg body
    /// still is 0,58.86,0.
    #[arg(long, value_name = "FX,FY,MZ", allow_hyphen_values = true)]
    wrench: String,
    /// Tension distribution method: "paper" (eq. (9) with the minimum-tension alpha rule,
    /// clamped at the limits, reports saturation; 4 cables) or "bounded" (exact limits,
    /// least 2-norm; fails with the bound that cannot be met).
    #[arg(long, value_parser = parse_method, default_value = "bounded")]
    method: TensionMethod,
    /// Robot file (TOML); default: the paper's robot.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Print JSON (keys: tensions, method, residual, saturated).
    #[arg(long)]
    json: bool,
}

fn load_robot(path: &Option<PathBuf>) -> Result<RobotFile> {
    let file = match path {
        None => RobotFile::default(),
        Some(p) => RobotFile::load(p)?,
    };
    // build once to validate (mass, anchors, ...)
    with_cables!(file.cables.len(), N => file.build::<N>().map(|_| ()).map_err(cdpr_sim::SimError::from))?;
    Ok(file)
}

/// `cdpr-aan robot`.
pub fn robot(args: RobotArgs) -> Result<()> {
    let file = load_robot(&args.robot)?;
    print!("{}", file.to_commented_toml());
    Ok(())
}

fn fmt_vec(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:10.6}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `cdpr-aan kinematics`.
pub fn kinematics(args: KinematicsArgs) -> Result<()> {
    let file = load_robot(&args.robot)?;
    let q = Pose::from(parse_triple(&args.pose, "--pose")?);
    let closure = with_cables!(file.cables.len(), N => kinematics_n::<N>(&file.build::<N>()?, &q, args.json))?;
    if !closure {
        bail!(
            "pose ({}, {}, {}) is outside the wrench-closure workspace: the cables cannot balance every wrench there",
            q.x,
            q.y,
            q.z
        );
    }
    Ok(())
}

fn kinematics_n<const N: usize>(
    robot: &CableRobot<N>,
    q: &Pose,
    json: bool,
) -> Result<bool, cdpr_sim::SimError> {
    let kin = robot.kinematics(q)?;
    let closure = is_wrench_closure(&kin);
    let null = null_vector(&kin);
    let rows: Vec<[f64; 3]> = (0..N)
        .map(|i| {
            [
                kin.jacobian[(i, 0)],
                kin.jacobian[(i, 1)],
                kin.jacobian[(i, 2)],
            ]
        })
        .collect();
    if json {
        let null_json: Option<Vec<f64>> = null.map(|n| n.as_slice().to_vec());
        let margin = wrench_closure_margin(&kin);
        let v = json!({
            "pose": [q.x, q.y, q.z],
            "lengths": kin.lengths.as_slice(),
            "jacobian": rows,
            "null_vector": null_json,
            "wrench_closure": closure,
            "closure_margin": margin,
        });
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        println!(
            "pose            x = {} m, y = {} m, phi = {} rad",
            q.x, q.y, q.z
        );
        println!("cable lengths   {} (m)", fmt_vec(kin.lengths.as_slice()));
        println!("Jacobian J (l_dot = J q_dot), rows [s_x, s_y, (b' x s)_z] / l:");
        for (i, r) in rows.iter().enumerate() {
            println!("  cable {}       {}", i + 1, fmt_vec(r));
        }
        match null {
            Some(n) => println!(
                "null vector n   {} (J^T n = 0, |n| = 1, sum > 0)",
                fmt_vec(n.as_slice())
            ),
            None if N > 4 => println!("null space      {}-dimensional (more than 4 cables)", N - 3),
            None => println!("null vector     undefined (J loses rank)"),
        }
        println!(
            "wrench closure  {}{}",
            if closure { "yes" } else { "no" },
            wrench_closure_margin(&kin)
                .map(|m| format!(
                    " (tension factor {m:.4}{})",
                    if N == 4 {
                        ", min n / max n"
                    } else {
                        ", 0 at the workspace edge, 1 at best"
                    }
                ))
                .unwrap_or_default()
        );
    }
    Ok(closure)
}

/// `cdpr-aan tensions`.
pub fn tensions(args: TensionsArgs) -> Result<()> {
    let file = load_robot(&args.robot)?;
    let q = Pose::from(parse_triple(&args.pose, "--pose")?);
    let w = Wrench::from(parse_triple(&args.wrench, "--wrench")?);
    let method = args.method;
    with_cables!(file.cables.len(), N => Ok::<_, cdpr_sim::SimError>(tensions_n::<N>(&file.build::<N>()?, &q, &w, method, args.json)))?
}

fn tensions_n<const N: usize>(
    robot: &CableRobot<N>,
    q: &Pose,
    w: &Wrench,
    method: TensionMethod,
    json: bool,
) -> Result<()> {
    let kin = robot
        .kinematics(q)
        .with_context(|| format!("pose ({}, {}, {})", q.x, q.y, q.z))?;
    let sol = match distribute(&kin, &(-w), robot.tension_min, robot.tension_max, method) {
        Ok(s) => s,
        Err(e @ TensionError::NotWrenchClosure { .. }) => {
            bail!("{e}; the paper method needs a wrench-closure pose (try --method bounded)")
        }
        Err(e) if !is_wrench_closure(&kin) => bail!(
            "pose ({}, {}, {}) is outside the wrench-closure workspace, so the cables cannot balance every wrench there: {e}",
            q.x,
            q.y,
            q.z
        ),
        Err(e) => bail!("{e}"),
    };
    let residual = (kin.cable_wrench(&sol.tensions) - w).norm();
    if json {
        let alpha = sol.alpha;
        let v = json!({
            "tensions": sol.tensions.as_slice(),
            "method": method.name(),
            "residual": residual,
            "saturated": sol.saturated,
            "alpha": alpha,
        });
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        println!("pose       x = {} m, y = {} m, phi = {} rad", q.x, q.y, q.z);
        println!(
            "wrench     fx = {} N, fy = {} N, mz = {} N m (applied by the cables)",
            w.x, w.y, w.z
        );
        println!("method     {}", method.name());
        println!("tensions   {} (N)", fmt_vec(sol.tensions.as_slice()));
        println!(
            "limits     [{}, {}] N",
            robot.tension_min, robot.tension_max
        );
        println!("residual   |-J^T tau - w| = {residual:.3e}");
        if sol.saturated {
            println!(
                "saturated  yes: a tension was clamped at tau_max, the applied wrench differs"
            );
        }
    }
    Ok(())
}
