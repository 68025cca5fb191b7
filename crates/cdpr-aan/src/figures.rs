//! The figures of docs/scenarios.md section 8, drawn from a [`Recorder`].

use crate::plot::Chart;
use crate::record::{Kept, Recorder};
use anyhow::Result;
use std::path::Path;

fn cycle_time(cycle: &[Kept]) -> impl Fn(&Kept) -> f64 + '_ {
    let t0 = cycle.first().map(|k| k.t).unwrap_or(0.0);
    move |k: &Kept| k.t - t0
}

/// Draws the five per-run figures into `dir`.
pub fn run_figures(dir: &Path, name: &str, rec: &Recorder) -> Result<()> {
    let cycle = rec.figure_cycle();
    let tc = cycle_time(cycle);
    Chart::new(
        &format!("{name}: desired path and end-effector path (last cycle)"),
        "x (m)",
        "y (m)",
    )
    .line(
        "desired q_d",
        cycle.iter().map(|k| (k.desired[0], k.desired[1])).collect(),
    )
    .line(
        "end-effector q",
        cycle.iter().map(|k| (k.pose[0], k.pose[1])).collect(),
    )
    .equal_aspect()
    .save(dir, "path")?;
    Chart::new(
        &format!("{name}: norms of the tracking errors (last cycle)"),
        "time in cycle (s)",
        "norm (m, rad mixed; m/s for r)",
    )
    .line("|e|", cycle.iter().map(|k| (tc(k), k.e_norm)).collect())
    .line("|r|", cycle.iter().map(|k| (tc(k), k.r_norm)).collect())
    .save(dir, "errors")?;
    let cables = cycle.first().map(|k| k.cables).unwrap_or(0);
    let mut tensions = Chart::new(
        &format!("{name}: cable tensions (last cycle)"),
        "time in cycle (s)",
        "tension (N)",
    );
    for i in 0..cables {
        tensions = tensions.line(
            format!("cable {}", i + 1),
            cycle.iter().map(|k| (tc(k), k.tensions[i])).collect(),
        );
    }
    tensions.save(dir, "tensions")?;
    let all = &rec.decimated;
    Chart::new(
        &format!("{name}: network output f_hat (whole run)"),
        "time (s)",
        "f_hat (N, N, N m)",
    )
    .line(
        "f_hat_x (N)",
        all.iter().map(|k| (k.t, k.f_hat[0])).collect(),
    )
    .line(
        "f_hat_y (N)",
        all.iter().map(|k| (k.t, k.f_hat[1])).collect(),
    )
    .line(
        "f_hat_phi (N m)",
        all.iter().map(|k| (k.t, k.f_hat[2])).collect(),
    )
    .save(dir, "fhat")?;
    Chart::new(
        &format!("{name}: Frobenius norm of the weights (whole run)"),
        "time (s)",
        "|W|_F",
    )
    .line("|W|_F", all.iter().map(|k| (k.t, k.w_norm)).collect())
    .save(dir, "weights_norm")?;
    Ok(())
}

/// Fig. 2: `k tanh(gamma x^3 / k)` (gamma = 0.01, k = 1.5) against `tanh(x)`.
pub fn dead_zone_figure(dir: &Path) -> Result<()> {
    use cdpr_core::controller::dead_zone::{dead_zone, scaled_dead_zone};
    let xs: Vec<f64> = (0..=800).map(|i| -10.0 + 20.0 * i as f64 / 800.0).collect();
    Chart::new("Fig. 2: dead-zone function and tanh", "x", "output")
        .line("tanh(x)", xs.iter().map(|&x| (x, x.tanh())).collect())
        .line(
            "tanh(0.01 x^3)",
            xs.iter().map(|&x| (x, dead_zone(x, 0.01))).collect(),
        )
        .line(
            "1.5 tanh(0.01 x^3 / 1.5)",
            xs.iter()
                .map(|&x| (x, scaled_dead_zone(x, 0.01, 1.5)))
                .collect(),
        )
        .save(dir, "fig02_dead_zone")
}

/// Fig. 15: `|tau0|` over the last cycle, PD-type against AAN.
pub fn effort_comparison(dir: &Path, aan: &Recorder, pd: &Recorder) -> Result<()> {
    let (a, p) = (aan.figure_cycle(), pd.figure_cycle());
    let (ta, tp) = (cycle_time(a), cycle_time(p));
    Chart::new(
        "Fig. 15: norm of tau0, PD-type (23) against AAN (10), last cycle",
        "time in cycle (s)",
        "|tau0| (N, N m mixed)",
    )
    .line(
        "AAN (sim2)",
        a.iter().map(|k| (ta(k), k.tau0_norm)).collect(),
    )
    .line(
        "PD-type (sim3)",
        p.iter().map(|k| (tp(k), k.tau0_norm)).collect(),
    )
    .save(dir, "fig15_effort")
}

/// Fig. 16: desired path, AAN path and PD path in the x-y plane, last cycle.
pub fn path_comparison(dir: &Path, aan: &Recorder, pd: &Recorder) -> Result<()> {
    let (a, p) = (aan.figure_cycle(), pd.figure_cycle());
    Chart::new(
        "Fig. 16: desired path, AAN and PD-type paths (last cycle)",
        "x (m)",
        "y (m)",
    )
    .line(
        "desired",
        a.iter().map(|k| (k.desired[0], k.desired[1])).collect(),
    )
    .line(
        "AAN (sim2)",
        a.iter().map(|k| (k.pose[0], k.pose[1])).collect(),
    )
    .line(
        "PD-type (sim3)",
        p.iter().map(|k| (k.pose[0], k.pose[1])).collect(),
    )
    .equal_aspect()
    .save(dir, "fig16_paths")
}
