//! `benchmark`'s tuned settings: the `tuned/` folder (a scenario file per law and per law,
//! subject and ability, `tuned.csv`) and the leaderboard's tuning section.

use crate::output::write_atomic;
use anyhow::{Context, Result};
use cdpr_sim::benchmark::{BenchmarkPlan, MIN_STEP, TunedCell, Tuning, with_absolute_paths};
use std::fmt::Write as _;
use std::path::Path;

/// The file name of a cell's scenario inside `tuned/<law>/` (`able-0.50.toml`).
pub fn cell_file(c: &TunedCell) -> String {
    if c.ability.is_nan() {
        format!("{}.toml", c.subject)
    } else {
        format!("{}-{:.2}.toml", c.subject, c.ability)
    }
}

fn values(c: &TunedCell) -> String {
    if c.values.is_empty() {
        return "(no free parameter)".into();
    }
    c.values
        .iter()
        .map(|v| format!("{} = {}", v.key, short(v.value)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A value with 4 significant digits.
fn short(v: f64) -> String {
    let s = format!("{v:.4e}");
    s.parse::<f64>().map_or(s, |x| format!("{x}"))
}

/// The cell whose settings `tuned/<law>.toml` carries: the able subject at the plan's
/// middle ability.
fn representative<'a>(plan: &BenchmarkPlan, cells: &[&'a TunedCell]) -> Option<&'a TunedCell> {
    let able: Vec<&&TunedCell> = cells.iter().filter(|c| c.subject == "able").collect();
    let mid = plan.abilities.get(plan.abilities.len() / 2).copied();
    able.iter()
        .find(|c| mid.is_some_and(|m| (c.ability - m).abs() < 1e-9))
        .or(able.first())
        .map(|c| **c)
        .or(cells.first().copied())
}

fn scenario_text(c: &TunedCell, header: &str) -> String {
    let mut s = with_absolute_paths(&c.scenario);
    s.name = format!("tuned-{}", s.name.trim_start_matches("bench-"));
    format!("{header}{}", s.to_toml())
}

/// Writes `tuned/`: per law `tuned/<law>.toml` (a complete scenario with the settings
/// tuned at the middle ability, and every ability's in its header) and
/// `tuned/<law>/<subject>-<ability>.toml` (one per cell), and `tuned/tuned.csv`.
pub fn write(dir: &Path, plan: &BenchmarkPlan, tuning: &Tuning, cells: &[TunedCell]) -> Result<()> {
    let root = dir.join("tuned");
    let mut csv = String::from(
        "law,subject,ability,met_limit,runs,rms_error_m,phase_assistance_n_s,need_matching,key,value\n",
    );
    for &law in &plan.laws {
        let mine: Vec<&TunedCell> = cells.iter().filter(|c| c.law == law).collect();
        let folder = root.join(law.name());
        std::fs::create_dir_all(&folder)
            .with_context(|| format!("cannot create {}", folder.display()))?;
        let mut header = format!(
            "# {law} tuned by `cdpr-aan benchmark` (docs/laws.md, \"Tuning\"): the least phase-averaged\n# force on the body (weight support included) that keeps the last cycle's RMS error within {} m, {} runs at most per\n# subject and ability. Settings by subject and ability (the files in tuned/{law}/):\n",
            tuning.error_limit, tuning.budget
        );
        for c in &mine {
            let _ = writeln!(
                header,
                "#   {} {}: {}{}",
                c.subject,
                if c.ability.is_nan() {
                    String::new()
                } else {
                    format!("{:.2}", c.ability)
                },
                values(c),
                if c.met_limit {
                    ""
                } else {
                    "  (limit not met: the least error)"
                }
            );
            let text = scenario_text(
                c,
                &format!(
                    "# {law} tuned for the {} subject{} (see tuned/{law}.toml)\n",
                    c.subject,
                    if c.ability.is_nan() {
                        String::new()
                    } else {
                        format!(" of ability {}", c.ability)
                    }
                ),
            );
            write_atomic(&folder.join(cell_file(c)), text.as_bytes())?;
            for v in &c.values {
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{},{:?},{:?},{:?},{},{:?}",
                    law,
                    c.subject,
                    if c.ability.is_nan() {
                        String::new()
                    } else {
                        format!("{:?}", c.ability)
                    },
                    c.met_limit,
                    c.runs,
                    c.row.rms_error_m,
                    c.row.need.phase_assistance_n_s,
                    c.row.need.need_matching,
                    v.key,
                    v.value
                );
            }
        }
        if let Some(c) = representative(plan, &mine) {
            let _ = writeln!(
                header,
                "# This file: the {} subject{}.\n",
                c.subject,
                if c.ability.is_nan() {
                    String::new()
                } else {
                    format!(" of ability {}", c.ability)
                }
            );
            write_atomic(
                &root.join(format!("{law}.toml")),
                scenario_text(c, &header).as_bytes(),
            )?;
        }
    }
    write_atomic(&root.join("tuned.csv"), csv.as_bytes())
}

fn list(v: &[f64]) -> String {
    if v.is_empty() {
        "-".into()
    } else {
        v.iter()
            .map(|a| format!("{a}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The leaderboard's tuning paragraph.
pub fn method(tuning: &Tuning) -> String {
    format!(
        "Tuning: every law tuned by the same deterministic optimiser over its declared free parameters and ranges (`Law::FREE`; docs/laws.md), in the scaled space (log where a range spans decades): a grid of g^d points with both ends of every range (g the largest with g^d <= {half}), then a compass search from the grid's best point (a step up and down each axis, halved from half the grid spacing when no step improves, down to {MIN_STEP}), at most {budget} noise-free runs per law, subject and ability, every law the same budget. The target at each ability: the least phase-averaged force on the body, weight support included, that keeps the last cycle's RMS error within {limit} m; where no setting tried meets it, the setting of least error (`closest` below). The search never starts from the scenario's values. The tuned settings are in `tuned/<law>.toml` and `tuned/<law>/<subject>-<ability>.toml` (complete scenarios for `cdpr-aan simulate`), and `tuned/tuned.csv`.",
        half = (tuning.budget / 2).max(1),
        budget = tuning.budget,
        limit = tuning.error_limit,
    )
}

/// The leaderboard's table of where each law met the limit and its tuned settings.
pub fn table(plan: &BenchmarkPlan, cells: &[TunedCell]) -> String {
    let mut md =
        String::from("| law | met the limit at | closest at (limit not met) |\n|---|---|---|\n");
    for &law in &plan.laws {
        let mine: Vec<&TunedCell> = cells
            .iter()
            .filter(|c| c.law == law && c.subject == "able")
            .collect();
        let met: Vec<f64> = mine
            .iter()
            .filter(|c| c.met_limit)
            .map(|c| c.ability)
            .collect();
        let not: Vec<f64> = mine
            .iter()
            .filter(|c| !c.met_limit)
            .map(|c| c.ability)
            .collect();
        let _ = writeln!(md, "| {law} | {} | {} |", list(&met), list(&not));
    }
    md.push_str("\nThe tuned settings, a row per law, subject and ability (the setting's noise-free run):\n\n| law | subject | ability | verdict | RMS error (m) | assistance, phase-averaged (N s) | need-matching | runs | settings |\n|---|---|---|---|---|---|---|---|---|\n");
    for c in cells {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.4} | {:.3} | {} | {} | {} |",
            c.law,
            c.subject,
            if c.ability.is_nan() {
                "-".into()
            } else {
                format!("{}", c.ability)
            },
            if c.row.failed.is_some() {
                "failed"
            } else if c.met_limit {
                "within"
            } else {
                "closest"
            },
            c.row.rms_error_m,
            c.row.need.phase_assistance_n_s,
            if c.row.need.need_matching.is_finite() {
                format!("{:.3}", c.row.need.need_matching)
            } else {
                "-".into()
            },
            c.runs,
            values(c),
        );
    }
    md
}
