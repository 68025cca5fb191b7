//! The figures of docs/scenarios.md section 8, drawn from a [`Recorder`] in the style of
//! [`crate::plot::Chart`]: legends beside the data, limits and the dead zone drawn, the
//! first cycle beside the last, one panel per axis where the scales differ.

use crate::plot::{Chart, Panels};
use crate::record::{Kept, Recorder};
use anyhow::Result;
use cdpr_sim::metrics::DEAD_ZONE_M;
use std::path::Path;

/// What a run's figures are read against.
pub struct RunContext<'a> {
    /// Run name.
    pub name: &'a str,
    /// Least and greatest tension (N).
    pub tension_limits: (f64, f64),
    /// A note for a run that did not track to the end (held by the supervisor, stopped).
    pub note: Option<String>,
}

fn cycle_time(cycle: &[Kept]) -> impl Fn(&Kept) -> f64 + '_ {
    let t0 = cycle.first().map(|k| k.t).unwrap_or(0.0);
    move |k: &Kept| k.t - t0
}

/// A series over one cycle against time in the cycle.
fn over_cycle(cycle: &[Kept], f: impl Fn(&Kept) -> f64) -> Vec<(f64, f64)> {
    let tc = cycle_time(cycle);
    cycle.iter().map(|k| (tc(k), f(k))).collect()
}

/// The x-y points of `pose` (desired or actual) over a cycle.
fn plane(cycle: &[Kept], pose: fn(&Kept) -> [f64; 3]) -> Vec<(f64, f64)> {
    cycle.iter().map(|k| (pose(k)[0], pose(k)[1])).collect()
}

/// The path figure of a run: the desired and actual x-y paths to scale (start dot,
/// direction arrow) above phi against time in the cycle.
fn path_figure(title: &str, cycle: &[Kept]) -> Panels {
    let xy = Chart::new("x-y plane, to scale", "x (m)", "y (m)")
        .equal_aspect()
        .line("desired q_d", plane(cycle, |k| k.desired))
        .line("end-effector q", plane(cycle, |k| k.pose));
    let phi = Chart::new("orientation phi", "time in cycle (s)", "phi (rad)")
        .line("desired q_d", over_cycle(cycle, |k| k.desired[2]))
        .line("end-effector q", over_cycle(cycle, |k| k.pose[2]));
    Panels::new(title).path_panel(xy).panel(phi, 230)
}

/// Draws the five per-run figures into `dir`.
pub fn run_figures(dir: &Path, ctx: &RunContext<'_>, rec: &Recorder) -> Result<()> {
    let name = ctx.name;
    let cycle = rec.figure_cycle();
    let note = ctx
        .note
        .as_ref()
        .map(|n| format!(" ({n})"))
        .unwrap_or_default();
    path_figure(
        &format!("{name}: desired and actual path, last cycle{note}"),
        cycle,
    )
    .save(dir, "path")?;

    // the first cycle beside the last: the learning the metrics speak of
    let first = &rec.first_cycle;
    let both = !first.is_empty() && first.as_ptr() != cycle.as_ptr() && first.len() > 1;
    let last_label = if both { "last cycle" } else { "the cycle" };
    let mut ep = Chart::new(
        "position error |e_p| = |(e_x, e_y)|",
        "time in cycle (s)",
        "|e_p| (m)",
    )
    .y_from_zero()
    .band(
        format!("dead-zone tunnel |e_p| <= {DEAD_ZONE_M} m"),
        0.0,
        DEAD_ZONE_M,
    );
    let mut r = Chart::new(
        "filtered error |r| = |e_dot + eta e|",
        "time in cycle (s)",
        "|r| (m/s and rad/s mixed)",
    )
    .y_from_zero();
    if both {
        ep = ep.line("cycle 1", over_cycle(first, |k| k.e_p));
        r = r.line("cycle 1", over_cycle(first, |k| k.r_norm));
    }
    ep = ep.line(last_label, over_cycle(cycle, |k| k.e_p));
    r = r.line(last_label, over_cycle(cycle, |k| k.r_norm));
    Panels::new(&format!(
        "{name}: tracking errors, {}{note}",
        if both {
            "first and last cycle"
        } else {
            "last cycle"
        }
    ))
    .panel(ep, 330)
    .panel(r, 300)
    .save(dir, "errors")?;

    let cables = cycle.first().map(|k| k.cables).unwrap_or(0);
    let (tau_min, tau_max) = ctx.tension_limits;
    let peak = cycle
        .iter()
        .flat_map(|k| k.tensions[..k.cables].iter().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    // tau_max is drawn when the tensions come near it; otherwise the title gives it
    let near_max = peak > 0.5 * tau_max;
    let mut tensions = Chart::new(
        &format!(
            "{name}: cable tensions, last cycle{}{note}",
            if near_max {
                String::new()
            } else {
                format!(" (tau_max = {tau_max} N, off the scale)")
            }
        ),
        "time in cycle (s)",
        "tension (N)",
    )
    .y_from_zero()
    .hline(format!("tau_min = {tau_min} N"), tau_min);
    if near_max {
        tensions = tensions.hline(format!("tau_max = {tau_max} N"), tau_max);
    }
    for i in 0..cables {
        tensions = tensions.line(
            format!("cable {}", i + 1),
            over_cycle(cycle, |k| k.tensions[i]),
        );
    }
    tensions.save(dir, "tensions")?;

    let all = &rec.decimated;
    let axis = |i: usize, label: &str, unit: &str| {
        Chart::new(label, "time (s)", unit)
            .line("", all.iter().map(|k| (k.t, k.f_hat[i])).collect())
            .colours_from(i)
    };
    Panels::new(&format!(
        "{name}: network output f_hat, whole run, one scale per axis{note}"
    ))
    .panel(axis(0, "f_hat_x", "f_hat_x (N)"), 230)
    .panel(axis(1, "f_hat_y", "f_hat_y (N)"), 230)
    .panel(axis(2, "f_hat_phi", "f_hat_phi (N m)"), 230)
    .save(dir, "fhat")?;
    Chart::new(
        &format!("{name}: Frobenius norm of the weights, whole run{note}"),
        "time (s)",
        "|W|_F",
    )
    .y_from_zero()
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
    Chart::new(
        "Fig. 15: norm of tau0, PD-type (23) against AAN (10), last cycle",
        "time in cycle (s)",
        "|tau0| (N, N m mixed)",
    )
    .y_from_zero()
    .line("AAN (sim2)", over_cycle(a, |k| k.tau0_norm))
    .line("PD-type (sim3)", over_cycle(p, |k| k.tau0_norm))
    .save(dir, "fig15_effort")
}

/// Fig. 16: desired, AAN and PD paths in the x-y plane (last cycle), and since the paths
/// lie within a line width of each other, their position errors and the difference below.
pub fn path_comparison(dir: &Path, aan: &Recorder, pd: &Recorder) -> Result<()> {
    let (a, p) = (aan.figure_cycle(), pd.figure_cycle());
    let xy = Chart::new("x-y plane, to scale", "x (m)", "y (m)")
        .equal_aspect()
        .line("desired", plane(a, |k| k.desired))
        .line("AAN (sim2)", plane(a, |k| k.pose))
        .line("PD-type (sim3)", plane(p, |k| k.pose));
    let errors = Chart::new(
        "the paths overlap at this scale: their position errors",
        "time in cycle (s)",
        "|e_p| (m)",
    )
    .y_from_zero()
    .line("AAN (sim2)", over_cycle(a, |k| k.e_p))
    .line("PD-type (sim3)", over_cycle(p, |k| k.e_p))
    .colours_from(1);
    // both recorders keep the same samples of the cycle (same dt, period and stride)
    let diff: Vec<(f64, f64)> = over_cycle(a, |k| k.e_p)
        .into_iter()
        .zip(p.iter().map(|k| k.e_p))
        .map(|((t, ea), ep)| (t, (ep - ea) * 1000.0))
        .collect();
    let difference = Chart::new(
        "difference: below 0 the PD-type error is smaller",
        "time in cycle (s)",
        "|e_p| PD - |e_p| AAN (mm)",
    )
    .hline("equal errors", 0.0)
    .line("PD - AAN", diff)
    .colours_from(4);
    Panels::new("Fig. 16: desired, AAN and PD-type paths, last cycle")
        .path_panel(xy)
        .panel(errors, 250)
        .panel(difference, 230)
        .save(dir, "fig16_paths")
}
