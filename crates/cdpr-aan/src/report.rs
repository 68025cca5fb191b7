//! `report.md` of `reproduce`: each of the paper's claims beside the measured value and a
//! plain verdict, the figures inline, and the table of reconstruction choices.

use crate::paper_rows::RunPeaks;
use crate::plot::Chart;
use anyhow::Result;
use cdpr_sim::paper::{self, Reproduction, Source};
use cdpr_sim::sweep::{ParamRange, SweepPoint};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The choices table, from docs/choices.md (single source).
const CHOICES: &str = include_str!("../../../docs/choices.md");

/// The claims as a Markdown table (also printed by `reproduce`): who claims what, the
/// measurement, and a verdict that says what was compared.
pub fn claims_table(r: &Reproduction) -> String {
    let mut s = String::from(
        "| claim | source | expected | measured | verdict: what was compared |\n|---|---|---|---|---|\n",
    );
    let cell = |t: &str| t.replace('|', "\\|");
    for c in r.claims() {
        let source = match c.source {
            Source::Paper(fig) => format!("paper, {fig}"),
            Source::Specification => {
                "scenario specification (docs/scenarios.md section 7), not the paper".into()
            }
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            cell(c.claim),
            cell(&source),
            cell(&c.expected),
            cell(&c.measured),
            cell(&c.compared)
        );
    }
    s
}

/// The assist-as-needed picture of the ability sweep: last-cycle effort and RMS error
/// against subject ability, both laws, and `ability_sweep.csv` beside them.
pub fn ability_figures(out: &Path, points: &[SweepPoint]) -> Result<()> {
    let params = [ParamRange::parse(paper::ABILITY_RANGE)?];
    crate::output::write_atomic(
        &out.join("ability_sweep.csv"),
        crate::tables::sweep_csv(&params, points).as_bytes(),
    )?;
    let series =
        |law: &str, f: &dyn Fn(&cdpr_sim::metrics::CycleMetrics) -> f64| -> Vec<(f64, f64)> {
            points
                .iter()
                .filter(|p| p.law.name() == law)
                .map(|p| {
                    let v = p.result.as_ref().map_or(f64::NAN, f);
                    (p.values[0].1, v)
                })
                .collect()
        };
    let failed: Vec<(f64, String)> = points
        .iter()
        .filter_map(|p| {
            p.result.as_ref().err().map(|e| {
                let law = if p.law == cdpr_core::controller::ControlLaw::Pd {
                    "PD-type"
                } else {
                    "AAN"
                };
                (p.values[0].1, format!("{law}: {e}"))
            })
        })
        .collect();
    let cycles = paper::ABILITY_CYCLES;
    let mut effort = Chart::new(
        &format!(
            "Assist as needed: robot effort against subject ability (last of {cycles} cycles)"
        ),
        "subject ability beta",
        "effort sum |tau0| dt (N s)",
    )
    .markers()
    .line("AAN (10)", series("aan", &|m| m.effort_integral))
    .line("PD-type (23)", series("pd", &|m| m.effort_integral))
    .y_from_zero();
    let mut error = Chart::new(
        &format!("Tracking error against subject ability (last of {cycles} cycles)"),
        "subject ability beta",
        "RMS position error (m)",
    )
    .markers()
    .line("AAN (10)", series("aan", &|m| m.rms_position_error_m))
    .line("PD-type (23)", series("pd", &|m| m.rms_position_error_m))
    .hline("dead-zone tunnel 0.05 m", cdpr_sim::metrics::DEAD_ZONE_M)
    .y_from_zero();
    for (x, why) in &failed {
        effort = effort.failed(*x, why);
        error = error.failed(*x, why);
    }
    effort.save(out, "ability_effort")?;
    error.save(out, "ability_error")?;
    Ok(())
}

/// The docs folder of the source tree this binary was built from, if it is still there.
fn docs_dir() -> Option<PathBuf> {
    std::fs::canonicalize(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs")).ok()
}

/// The relative path from the folder `from` to `to` (both absolute, canonical).
fn relative(from: &Path, to: &Path) -> PathBuf {
    let (a, b): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut p = PathBuf::new();
    for _ in common..a.len() {
        p.push("..");
    }
    for c in &b[common..] {
        p.push(c);
    }
    p
}

/// The report's links to docs pages (`](scenarios.md)`, written relative to docs/ in
/// docs/choices.md) made to work from the report's folder `out`: relative to the source
/// tree's docs/ when it is there and `out` is inside that tree, otherwise the link becomes
/// plain text naming the page.
pub fn with_docs_links(report: &str, out: &Path) -> String {
    let out_abs = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map_or_else(
            || std::env::current_dir().ok(),
            |p| std::fs::canonicalize(p).ok(),
        )
        .and_then(|p| out.file_name().map(|n| p.join(n)));
    // a link climbs no further than the repository the docs are in: from a folder outside
    // it (`--out /tmp/x`) the page is named instead
    let docs = docs_dir()
        .zip(out_abs)
        .filter(|(d, o)| d.parent().is_some_and(|root| o.starts_with(root)))
        .map(|(d, o)| relative(&o, &d));
    let mut s = String::with_capacity(report.len());
    let mut rest = report;
    // `[text](page.md)`: a bare page name is a docs page
    while let Some(i) = rest.find("](") {
        let (head, tail) = rest.split_at(i);
        let end = tail.find(')');
        let target = end.map(|e| &tail[2..e]);
        match (target, end) {
            (Some(t), Some(e)) if t.ends_with(".md") && !t.contains('/') && !t.contains(':') => {
                match &docs {
                    Some(d) => {
                        s.push_str(head);
                        let _ = write!(s, "]({})", d.join(t).display());
                    }
                    None => {
                        // drop the link: `[docs/x.md]` becomes `docs/x.md`
                        let open = head.rfind('[').unwrap_or(head.len());
                        s.push_str(&head[..open]);
                        s.push_str(head.get(open + 1..).unwrap_or_default());
                    }
                }
                rest = &tail[e + 1..];
            }
            _ => {
                s.push_str(head);
                s.push_str("](");
                rest = &tail[2..];
            }
        }
    }
    s.push_str(rest);
    s
}

/// Share of the paper robot's frame (the anchors' box, `resolution`^2 cell centres) that
/// is wrench-closure at every orientation of `phis`, for its crossed cables and for the same
/// robot with each attachment mirrored in x (cables that do not cross).
fn crossing_shares(resolution: usize, phis: &[f64]) -> (f64, f64) {
    use cdpr_core::robot::CableRobot;
    let crossed = CableRobot::paper();
    let mut uncrossed = crossed.clone();
    for c in &mut uncrossed.cables {
        c.attachment.x = -c.attachment.x;
    }
    let share = |robot: &CableRobot<4>| {
        let spec = cdpr_sim::workspace::MapSpec::frame(
            robot,
            resolution,
            phis.to_vec(),
            cdpr_core::math::Wrench::zeros(),
        );
        let (xs, ys) = (spec.xs(), spec.ys());
        let inside = ys
            .iter()
            .flat_map(|y| xs.iter().map(move |x| (*x, *y)))
            .filter(|&(x, y)| {
                phis.iter().all(|&phi| {
                    cdpr_sim::workspace::closure_margin(
                        robot,
                        &cdpr_core::math::Pose::new(x, y, phi),
                    ) > 0.0
                })
            })
            .count();
        inside as f64 / (xs.len() * ys.len()) as f64
    };
    (share(&crossed), share(&uncrossed))
}

/// Grid cells per axis of the crossing comparison (as `cdpr-aan workspace`'s default).
const CROSSING_RESOLUTION: usize = 100;

/// The claims the paper makes in its text (Theorem 1, Remarks, Section 4) and the one the
/// ability sweep adds, with what was measured here; the ones not measured say so.
fn unstated_claims(r: &Reproduction, ability: &[SweepPoint], peaks: &RunPeaks) -> String {
    let mut s = String::from(
        "\n## The paper's other claims, and what the ability sweep adds\n\n| claim | who claims it | measured here | verdict |\n|---|---|---|---|\n",
    );
    // Theorem 1 and Property 3: the proof assumes gamma < gamma_M
    let gamma = cdpr_core::controller::ControllerConfig::paper().gamma;
    let gamma_m = cdpr_core::controller::dead_zone::gamma_m();
    let last = r.sims.first().and_then(|sim| sim.last_cycle());
    let _ = writeln!(
        s,
        "| Theorem 1: the errors are uniformly ultimately bounded for K_d meeting (13); its proof uses Property 3 (iv), which holds for gamma < gamma_M | paper, Section 3 | gamma_M = {gamma_m:.4} (computed); Table 1's gamma = {gamma} is {:.1} times it. Condition (13)'s constants (kappa_1, chi, psi_1, rho_2, vartheta) are not given, so (13) and the ultimate bound are not evaluated | outside the proof: the paper's own gains are not covered by its stability argument; the runs stay bounded anyway (sim1 last-cycle RMS e_p = {} m) |",
        gamma / gamma_m,
        last.map_or("-".into(), |c| format!("{:.4}", c.rms_position_error_m))
    );
    // Section 4: crossing the cables enlarges the workspace
    let phis: Vec<f64> = (0..9).map(|i| -0.9 + 1.3 * i as f64 / 8.0).collect();
    let (c0, u0) = crossing_shares(CROSSING_RESOLUTION, &[0.0]);
    let (cr, ur) = crossing_shares(CROSSING_RESOLUTION, &phis);
    let _ = writeln!(
        s,
        "| crossing the cables enlarges the wrench-closure workspace | paper, Section 4 | share of the frame ({n} x {n} cells): crossed {:.1}% against uncrossed {:.1}% at phi = 0; {:.1}% against {:.1}% at every phi of [-0.9, 0.4] (9 orientations) | {} |",
        100.0 * c0,
        100.0 * u0,
        100.0 * cr,
        100.0 * ur,
        if c0 > u0 && cr > ur {
            "holds"
        } else {
            "does not hold"
        },
        n = CROSSING_RESOLUTION
    );
    // the ability sweep: where AAN spends more than PD, and where the paper's ratio lies
    let effort = |law: &str, v: f64| {
        ability
            .iter()
            .find(|p| p.law.name() == law && (p.values[0].1 - v).abs() < 1e-9)
            .and_then(|p| p.result.as_ref().ok())
            .map(|m| m.effort_integral)
    };
    let mut values: Vec<f64> = ability.iter().map(|p| p.values[0].1).collect();
    values.dedup();
    let pairs: Vec<(f64, f64, f64)> = values
        .iter()
        .filter_map(|&v| Some((v, effort("aan", v)?, effort("pd", v)?)))
        .collect();
    let more: Vec<String> = pairs
        .iter()
        .filter(|(_, a, p)| a > p)
        .map(|(v, a, p)| format!("{v:.1} ({a:.1} vs {p:.1} N s)"))
        .collect();
    let ratio_at = pairs
        .windows(2)
        .find(|w| {
            let (r0, r1) = (w[0].2 / w[0].1, w[1].2 / w[1].1);
            (r0 - paper::PAPER_EFFORT_RATIO) * (r1 - paper::PAPER_EFFORT_RATIO) <= 0.0
        })
        .map_or("at no ability swept".to_string(), |w| {
            format!(
                "between ability {:.1} (PD/AAN {:.2}) and {:.1} ({:.2})",
                w[0].0,
                w[0].2 / w[0].1,
                w[1].0,
                w[1].2 / w[1].1
            )
        });
    let _ = writeln!(
        s,
        "| the AAN law spends less effort than the PD-type law | paper, Fig. 15 (one subject) | AAN spends more than PD at ability {}; the paper's ratio {} lies {ratio_at} | {} |",
        if more.is_empty() {
            "none".to_string()
        } else {
            more.join(", ")
        },
        paper::PAPER_EFFORT_RATIO,
        match pairs
            .iter()
            .filter(|(_, a, p)| a > p)
            .map(|t| t.0)
            .reduce(f64::max)
        {
            None => "holds at every ability swept".to_string(),
            Some(v) => format!(
                "holds above ability {v:.1} only: for weaker subjects the AAN law spends more (the paper's one subject does not show this)"
            ),
        }
    );
    // Remark 3: with the error inside the dead zone, dW/dt ~ -rho Gamma W: sim2's norm of W
    // at the end of each cycle against the rate rho Gamma
    let sim2 = cdpr_sim::Scenario::builtin("sim2");
    if let Some(sc) = sim2 {
        let c = sc.controller.config();
        let rate = c.rho * c.adaptation_gain;
        let period = sc.trajectory().map_or(3.0, |t| t.period());
        let mut norms = vec![r.w_start_sim2()];
        norms.extend(r.sims[1].cycles.iter().map(|m| m.final_w_hat_norm));
        // the forgetting regime: cycles that end above 10 times the final norm (below it, the
        // norm settles where learning balances forgetting)
        let floor = norms[norms.len() - 1];
        let rates: Vec<f64> = norms
            .windows(2)
            .filter(|w| w[1] > 10.0 * floor && w[0] > 0.0)
            .map(|w| (w[0] / w[1]).ln() / period)
            .collect();
        let lo = rates.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = rates.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let worst = rates
            .iter()
            .map(|k| (k - rate).abs() / rate)
            .fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "| Remark 3: rho sets how fast the network forgets (the weights' norm decays at about rho Gamma while the error is small) | paper, Remark 3 | sim2: the norm of W falls from {:.2} at {} over its first {} cycle(s) (those ending above 10 times its final {floor:.4}, where learning balances forgetting), against rho Gamma = {} x {} = {rate:.3} 1/s | {} |",
            norms[0],
            if (hi - lo).abs() < 5e-4 {
                format!("{lo:.3} 1/s")
            } else {
                format!("{lo:.3} to {hi:.3} 1/s")
            },
            rates.len(),
            c.rho,
            c.adaptation_gain,
            if !rates.is_empty() && worst <= 0.25 {
                format!(
                    "holds: every cycle's rate within {:.0}% of rho Gamma (slower: the learning term still acts)",
                    100.0 * worst
                )
            } else {
                format!(
                    "does not hold: a cycle's rate is {:.0}% off rho Gamma",
                    100.0 * worst
                )
            }
        );
    }
    s.push_str(&remark_rows(r));
    s.push_str(&crate::paper_rows::rows(r, peaks));
    s
}

/// sim2's start-up step, explained with its numbers: the raw backward difference of e_dot
/// (the paper's scenarios keep it) feeds the network an alternating e_ddot in the first
/// periods; with the 5 ms filter that new scenarios get by default the step is smaller.
fn startup_step(r: &Reproduction) -> String {
    let raw: Vec<f64> = r.sims[1]
        .cycles
        .iter()
        .map(|c| c.max_tension_rate_n_per_ms)
        .collect();
    let filtered = cdpr_sim::Scenario::builtin("sim2")
        .ok_or_else(|| "no scenario sim2".to_string())
        .and_then(|base| {
            let params = [
                ParamRange::parse("controller.accel_filter_time=0.005:0.005:1")
                    .map_err(|e| e.to_string())?,
            ];
            let options = cdpr_sim::run::RunOptions {
                cycles: Some(1),
                initial_weights: Some(r.sims[0].final_weights.clone()),
            };
            cdpr_sim::sweep::sweep(&base, &params, false, &options, &|| {})
                .map_err(|e| e.to_string())
        })
        .ok()
        .and_then(|p| {
            p.first()
                .and_then(|p| p.result.as_ref().ok().map(|m| m.max_tension_rate_n_per_ms))
        });
    let (Some(first), Some(later)) = (raw.first(), raw.get(1)) else {
        return String::new();
    };
    format!(
        "sim2's first periods step the tensions by up to {first:.1} N/ms (cycle 1's largest rate; cycle 2's is {later:.4} N/ms): sim2 starts from sim1's weights, and e_ddot, an input of the network, is the raw backward difference of e_dot (`accel_filter_time = 0`, as the paper's scenarios keep it), which alternates in the first periods and makes f_hat alternate with it. It is kept so that the reproduction stays the paper's; with the 5 ms filter that scenario files get by default the first cycle's largest rate is {} N/ms.\n\n",
        filtered.map_or("(not measured)".to_string(), |v| format!("{v:.2}"))
    )
}

/// Remark 5 (larger eta, K_p, K_d: less error outside the dead zone) on sim1's first cycle,
/// whose sag is outside the 0.05 m tunnel, each gain at 0.5, 1 and 2 times Table 1's; and
/// Remark 2 (an estimated Jacobian) as sim2 with the controller's anchors displaced, for
/// as many cycles as the ability sweep.
fn remark_rows(r: &Reproduction) -> String {
    let mut s = String::new();
    let sweep = |base: &str, key: &str, options: &cdpr_sim::run::RunOptions| {
        let base =
            cdpr_sim::Scenario::builtin(base).ok_or_else(|| format!("no scenario {base}"))?;
        let params = [ParamRange::parse(key).map_err(|e| e.to_string())?];
        cdpr_sim::sweep::sweep(&base, &params, false, options, &|| {}).map_err(|e| e.to_string())
    };
    let first_cycle = cdpr_sim::run::RunOptions {
        cycles: Some(1),
        initial_weights: None,
    };
    let mut cells = Vec::new();
    let mut holds = true;
    for (name, key) in [
        ("K_p", "controller.kp*=log:0.5:2:3"),
        ("K_d", "controller.kd*=log:0.5:2:3"),
        ("eta", "controller.eta*=log:0.5:2:3"),
    ] {
        match sweep("sim1", key, &first_cycle) {
            Ok(points) => {
                let errs: Vec<Option<f64>> = points
                    .iter()
                    .map(|p| p.result.as_ref().ok().map(|m| m.max_position_error_m))
                    .collect();
                let falls = errs
                    .windows(2)
                    .all(|w| matches!((w[0], w[1]), (Some(a), Some(b)) if b < a));
                holds &= falls;
                let text: Vec<String> = errs
                    .iter()
                    .map(|e| e.map_or("failed".into(), |e| format!("{e:.4}")))
                    .collect();
                cells.push(format!("{name}: {} m", text.join(" / ")));
            }
            Err(e) => {
                holds = false;
                cells.push(format!("{name}: could not run ({e})"));
            }
        }
    }
    let _ = writeln!(
        s,
        "| Remark 5: larger eta, K_p, K_d give less error outside the dead zone | paper, Remark 5 | sim1's first cycle (its sag lies outside the 0.05 m tunnel), max e_p at 0.5 / 1 / 2 times each gain, the others at Table 1's: {} | {} |",
        cells.join("; "),
        if holds {
            "holds for each gain"
        } else {
            "does not hold for every gain"
        }
    );
    let sim2 = cdpr_sim::run::RunOptions {
        cycles: Some(paper::ABILITY_CYCLES),
        initial_weights: Some(r.sims[0].final_weights.clone()),
    };
    match sweep("sim2", "faults.anchor_error=0:0.02:3", &sim2) {
        Ok(points) => {
            let rms: Vec<Option<f64>> = points
                .iter()
                .map(|p| p.result.as_ref().ok().map(|m| m.rms_position_error_m))
                .collect();
            let text: Vec<String> = rms
                .iter()
                .map(|e| e.map_or("failed".into(), |e| format!("{e:.4}")))
                .collect();
            let inside = rms
                .iter()
                .all(|e| e.is_some_and(|e| e <= cdpr_sim::metrics::DEAD_ZONE_M));
            let _ = writeln!(
                s,
                "| Remark 2: an estimated Jacobian J_hat can replace the exact one | paper, Remark 2 | sim2 ({} cycles) with every anchor of the controller's model displaced by 0, 1 and 2 cm (`faults.anchor_error`, one seeded draw of directions): last-cycle RMS e_p {} m | {} |",
                paper::ABILITY_CYCLES,
                text.join(" / "),
                if inside {
                    "holds here: the error stays inside the dead-zone tunnel with anchors off by 2 cm"
                } else {
                    "does not hold at 2 cm: the error leaves the tunnel"
                }
            );
        }
        Err(e) => {
            let _ = writeln!(
                s,
                "| Remark 2: an estimated Jacobian J_hat can replace the exact one | paper, Remark 2 | could not run: {e} | unchecked |"
            );
        }
    }
    s
}

/// The whole report.
pub fn render(r: &Reproduction, ability: &[SweepPoint], peaks: &RunPeaks) -> String {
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
    s.push_str(&unstated_claims(r, ability, peaks));
    let _ = writeln!(
        s,
        "\n![Remark 1: local stiffness of the dead-zone term against the PD's](remark1_stiffness.png)"
    );
    let _ = writeln!(
        s,
        "\nThe PD-to-AAN effort ratio differs from the paper's {} because the paper's subject model is",
        paper::PAPER_EFFORT_RATIO
    );
    let _ = writeln!(
        s,
        "unknown (docs/scenarios.md section 7): the direction, more effort for a smaller error, is the paper's; the size is not."
    );
    let _ = writeln!(
        s,
        "The thresholds are those of `cdpr_sim::paper`, which the tests use too.\n"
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
        if file == "sim2/tensions.png" {
            s.push_str(&startup_step(r));
        }
        if file.ends_with("errors.png") {
            let _ = writeln!(
                s,
                "|e_p| is the position error in x and y only, `|(e_x, e_y)|` (m); the orientation error e_phi (rad) is in `summary.json` per cycle (docs/choices.md).\n"
            );
        }
    }
    let _ = writeln!(s, "## Assist as needed: effort against subject ability\n");
    let _ = writeln!(
        s,
        "sim2's setting (rho = 0.1, sim1's weights) with the subject's ability swept from 0 to 1, {} cycles each; every point with every metric is in `ability_sweep.csv`.\n",
        paper::ABILITY_CYCLES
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
            .find(|p| p.law.name() == law && (p.values[0].1 - v).abs() < 1e-9)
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// report.md includes docs/choices.md, whose links are relative to docs/: from the
    /// report's folder they must point at the docs (results/paper/ -> ../../docs/).
    #[test]
    fn docs_links_work_from_the_report_folder() {
        let text = "see [docs/scenarios.md](scenarios.md) and ![f](fig.png), [web](https://x/y.md)";
        let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../target"))
            .join(format!("cdpr-report-links-{}", std::process::id()));
        let out = root.join("results").join("paper");
        std::fs::create_dir_all(&out).unwrap();
        let linked = with_docs_links(text, &out);
        let target = linked
            .split("[docs/scenarios.md](")
            .nth(1)
            .and_then(|r| r.split(')').next())
            .unwrap();
        assert!(target.ends_with("docs/scenarios.md"), "{linked}");
        assert!(
            out.join(target).is_file(),
            "{target} from {}",
            out.display()
        );
        assert!(linked.contains("![f](fig.png)") && linked.contains("[web](https://x/y.md)"));
        // choices.md's links are relative to docs/
        assert!(CHOICES.contains("](scenarios.md)"));
        let _ = std::fs::remove_dir_all(&root);
        // outside the repository the page is named, not linked by a climb out of it
        let away = std::env::temp_dir().join(format!("cdpr-report-away-{}", std::process::id()));
        std::fs::create_dir_all(&away).unwrap();
        let named = with_docs_links(text, &away.join("paper"));
        assert!(named.contains("see docs/scenarios.md and"), "{named}");
        assert!(!named.contains(".."), "{named}");
        let _ = std::fs::remove_dir_all(&away);
    }

    /// Section 4's claim, measured: crossing the cables enlarges the wrench-closure
    /// workspace (86.0% against 74.0% of the frame at phi = 0; 51.9% against 0% at every
    /// orientation of [-0.9, 0.4], as `cdpr-aan workspace` reports for the crossed robot).
    #[test]
    fn crossed_cables_enlarge_the_workspace() {
        let (c, u) = crossing_shares(CROSSING_RESOLUTION, &[0.0]);
        assert!(
            (c - 0.860).abs() < 5e-4 && (u - 0.740).abs() < 5e-4,
            "{c} {u}"
        );
        let phis: Vec<f64> = (0..9).map(|i| -0.9 + 1.3 * i as f64 / 8.0).collect();
        let (c, u) = crossing_shares(CROSSING_RESOLUTION, &phis);
        assert!((c - 0.519).abs() < 5e-4 && u == 0.0, "{c} {u}");
    }
}
