//! `report.md` of `reproduce`: each of the paper's claims beside the measured value and a
//! plain verdict, the figures inline, and the table of reconstruction choices.

use crate::commands::sim::{PAPER_RATIO, Reproduction};
use crate::plot::Chart;
use anyhow::Result;
use cdpr_sim::Scenario;
use cdpr_sim::run::RunOptions;
use cdpr_sim::sweep::{ParamRange, SweepPoint, sweep};
use std::fmt::Write;
use std::path::Path;

/// The choices table, from docs/choices.md (single source).
const CHOICES: &str = include_str!("../../../docs/choices.md");

/// Dead-zone width the claims use (m): `|e|` below this counts as inside the tunnel.
pub const DEAD_ZONE_M: f64 = 0.05;

fn verdict(ok: bool) -> &'static str {
    if ok { "holds" } else { "does not hold" }
}

/// One claim row: (claim, paper, measured, verdict).
fn claims(r: &Reproduction) -> Vec<(String, String, String, String)> {
    let [s1, s2, s3] = &r.sims;
    let last = |s: &cdpr_sim::run::RunSummary| s.last_cycle().cloned().unwrap_or_default();
    let (l1, l2, l3) = (last(s1), last(s2), last(s3));
    let min_tension = s1
        .cycles
        .iter()
        .map(|c| c.min_tension_n)
        .fold(f64::INFINITY, f64::min);
    let w2 = s2
        .cycles
        .get(1)
        .map(|c| c.final_w_hat_norm)
        .unwrap_or(f64::NAN);
    let first_sag = s1
        .cycles
        .first()
        .map(|c| c.max_position_error_m)
        .unwrap_or(f64::NAN);
    let frac = w2 / r.w_start_sim2;
    vec![
        (
            "sim1: stable tracking, error mainly from the dead zone (Figs. 5-6)".into(),
            "bounded error inside the tunnel".into(),
            format!(
                "last-cycle RMS |e_p| = {:.4} m (dead zone {DEAD_ZONE_M} m)",
                l1.rms_position_error_m
            ),
            verdict(l1.rms_position_error_m < DEAD_ZONE_M).into(),
        ),
        (
            "sim1: the network learns gravity slowly (docs/scenarios.md section 7 expects a first-cycle sag of about 0.2 m)".into(),
            "about 0.2 m".into(),
            format!("cycle-1 max |e_p| = {first_sag:.3} m"),
            verdict((0.1..0.3).contains(&first_sag)).into(),
        ),
        (
            "sim1: positive tensions in every cable (Fig. 7)".into(),
            ">= tau_min = 5 N".into(),
            format!("least tension over 20 cycles = {min_tension:.3} N"),
            verdict(min_tension >= 5.0 - 1e-9).into(),
        ),
        (
            "sim2: the NN term decreases rapidly toward zero (Figs. 13-14)".into(),
            "|W| fades within a few cycles".into(),
            format!(
                "|W| after 2 cycles = {w2:.4} ({:.2}% of its start {:.3})",
                100.0 * frac,
                r.w_start_sim2
            ),
            verdict(frac < 0.05).into(),
        ),
        (
            "sim3 vs sim2: PD-type effort higher, last cycle (Fig. 15)".into(),
            format!("ratio {PAPER_RATIO} (230% higher)"),
            format!(
                "ratio {:.2} ({:.3} N s over {:.3} N s)",
                r.ratio, l3.effort_integral, l2.effort_integral
            ),
            format!(
                "{} (higher); the size differs from the paper's",
                verdict(r.ratio > 1.0)
            ),
        ),
        (
            "sim3 vs sim2: PD-type position error smaller (Fig. 16)".into(),
            "smaller".into(),
            format!(
                "RMS |e_p| PD {:.4} m, AAN {:.4} m",
                l3.rms_position_error_m, l2.rms_position_error_m
            ),
            verdict(l3.rms_position_error_m < l2.rms_position_error_m).into(),
        ),
    ]
}

/// The claims as a Markdown table (also printed by `reproduce`).
pub fn claims_table(r: &Reproduction) -> String {
    let mut s = String::from("| claim | paper | measured | verdict |\n|---|---|---|---|\n");
    let cell = |t: &str| t.replace('|', "\\|");
    for (c, p, m, v) in claims(r) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            cell(&c),
            cell(&p),
            cell(&m),
            cell(&v)
        );
    }
    s
}

/// The assist-as-needed picture: last-cycle effort and RMS error against subject ability,
/// both laws, starting from sim1's weights like sim2/sim3. Returns the points.
pub fn ability_curve(out: &Path) -> Result<Vec<SweepPoint>> {
    let base = Scenario::resolve("sim2")?;
    let w = cdpr_sim::weights::load(
        &out.join("sim1").join("weights.csv"),
        base.controller.config().neurons(),
    )?;
    let params = [ParamRange::parse("subject.ability=0:1:11")?];
    let options = RunOptions {
        cycles: Some(3),
        initial_weights: Some(w),
    };
    let points = sweep(&base, &params, true, &options, &|| {})?;
    let series =
        |law: &str, f: &dyn Fn(&cdpr_sim::metrics::CycleMetrics) -> f64| -> Vec<(f64, f64)> {
            points
                .iter()
                .filter(|p| p.law == law)
                .filter_map(|p| p.result.as_ref().ok().map(|m| (p.values[0].1, f(m))))
                .collect()
        };
    Chart::new(
        "Assist as needed: robot effort against subject ability (last of 3 cycles)",
        "subject ability beta",
        "effort sum |tau0| dt (N s)",
    )
    .line("AAN (10)", series("aan", &|m| m.effort_integral))
    .line("PD-type (23)", series("pd", &|m| m.effort_integral))
    .save(out, "ability_effort")?;
    Chart::new(
        "Tracking error against subject ability (last of 3 cycles)",
        "subject ability beta",
        "RMS position error (m)",
    )
    .line("AAN (10)", series("aan", &|m| m.rms_position_error_m))
    .line("PD-type (23)", series("pd", &|m| m.rms_position_error_m))
    .save(out, "ability_error")?;
    Ok(points)
}

/// The whole report.
pub fn render(r: &Reproduction, ability: &[SweepPoint]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Reproduction of Jabbari Asl & Yoon, bounded assist-as-needed control of a planar CDPR\n"
    );
    let _ = writeln!(
        s,
        "Generated by `cdpr-aan reproduce` (cdpr-aan {}). Scenarios `sim1`, `sim2`, `sim3` follow",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "`docs/scenarios.md` to the letter; sim2 and sim3 start from sim1's final weights.\n"
    );
    let _ = writeln!(s, "## The paper's claims beside the measured values\n");
    s.push_str(&claims_table(r));
    let _ = writeln!(
        s,
        "\nThe PD-to-AAN effort ratio differs from the paper's 3.3 because the paper's subject model is"
    );
    let _ = writeln!(
        s,
        "unknown (docs/scenarios.md section 7); the qualitative claim, more effort for a smaller error, is what is checked.\n"
    );
    let _ = writeln!(s, "## Per-cycle numbers (last cycle)\n");
    let _ = writeln!(
        s,
        "| run | law | subject | effort (N s) | NN effort (N s) | subject effort (N s) | RMS e_p (m) | max e_p (m) | max e_phi (rad) | tension range (N) | final W |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for sim in &r.sims {
        if let Some(c) = sim.last_cycle() {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.4} | {:.4} | {:.4} | {:.2} to {:.2} | {:.4} |",
                sim.scenario,
                sim.law,
                sim.subject,
                c.effort_integral,
                c.nn_effort_integral,
                c.subject_effort_integral,
                c.rms_position_error_m,
                c.max_position_error_m,
                c.max_orientation_error_rad,
                c.min_tension_n,
                c.max_tension_n,
                c.final_w_hat_norm
            );
        }
    }
    let _ = writeln!(
        s,
        "\nEvery cycle of every run is in `summary.json` (and `simN/summary.json`); every sample in `simN/timeseries.csv`.\n"
    );
    let _ = writeln!(s, "## Figures\n");
    let figs: [(&str, &str); 13] = [
        ("Fig. 2: dead-zone function", "fig02_dead_zone.png"),
        ("Fig. 5: sim1 paths", "sim1/path.png"),
        ("Fig. 6: sim1 error norms", "sim1/errors.png"),
        ("Fig. 7: sim1 tensions", "sim1/tensions.png"),
        ("Fig. 8: sim1 f_hat", "sim1/fhat.png"),
        ("Fig. 9: sim1 |W|", "sim1/weights_norm.png"),
        ("Fig. 10: sim2 paths", "sim2/path.png"),
        ("Fig. 11: sim2 error norms", "sim2/errors.png"),
        ("Fig. 12: sim2 tensions", "sim2/tensions.png"),
        ("Fig. 13: sim2 f_hat", "sim2/fhat.png"),
        ("Fig. 14: sim2 |W|", "sim2/weights_norm.png"),
        ("Fig. 15: |tau0|, PD-type against AAN", "fig15_effort.png"),
        ("Fig. 16: paths, PD-type against AAN", "fig16_paths.png"),
    ];
    for (title, file) in figs {
        let _ = writeln!(s, "### {title}\n\n![{title}]({file})\n");
    }
    let _ = writeln!(s, "## Assist as needed: effort against subject ability\n");
    let _ = writeln!(
        s,
        "sim2's setting (rho = 0.1, sim1's weights) with the subject's ability swept from 0 to 1, 3 cycles each.\n"
    );
    let _ = writeln!(
        s,
        "![effort against ability](ability_effort.png)\n\n![error against ability](ability_error.png)\n"
    );
    let _ = writeln!(
        s,
        "| ability | AAN effort (N s) | PD effort (N s) | AAN RMS e_p (m) | PD RMS e_p (m) |\n|---|---|---|---|---|"
    );
    let pick = |law: &str, v: f64| {
        ability
            .iter()
            .find(|p| p.law == law && (p.values[0].1 - v).abs() < 1e-9)
            .map(|p| p.result.as_ref())
    };
    for i in 0..=10 {
        let v = i as f64 / 10.0;
        let f = |m: Option<Result<&cdpr_sim::metrics::CycleMetrics, &String>>,
                 g: fn(&cdpr_sim::metrics::CycleMetrics) -> f64| match m {
            Some(Ok(m)) => format!("{:.4}", g(m)),
            Some(Err(e)) => e.replace('|', "/"),
            None => "-".into(),
        };
        let (a, p) = (pick("aan", v), pick("pd", v));
        let _ = writeln!(
            s,
            "| {v:.1} | {} | {} | {} | {} |",
            f(a, |m| m.effort_integral),
            f(p, |m| m.effort_integral),
            f(a, |m| m.rms_position_error_m),
            f(p, |m| m.rms_position_error_m)
        );
    }
    let _ = writeln!(s, "\n## How the paper's gaps were closed\n");
    let _ = writeln!(s, "From `docs/choices.md`:\n");
    let body = CHOICES.split_once('\n').map(|(_, b)| b).unwrap_or(CHOICES);
    s.push_str(body);
    s
}
