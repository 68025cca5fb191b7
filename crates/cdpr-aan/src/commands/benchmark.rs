//! `benchmark`: every assistance law on the same robot, subject and metrics over an
//! ability sweep (`cdpr_sim::benchmark`), as `leaderboard.csv`, `leaderboard.md` and figures.

use crate::manifest::{self, Started};
use crate::output::{OutputFolder, write_atomic};
use crate::plot::Chart;
use anyhow::Result;
use cdpr_core::controller::ControlLaw;
use cdpr_sim::benchmark::{
    BenchmarkPlan, BenchmarkRow, DEFAULT_BUDGET, ERROR_LIMIT_M, IdealRow, LawSummary, PlanArgument,
    TunedCell, Tuning, ideal_index, ideal_rows, run_benchmark, run_count, summaries,
    tune_benchmark, tuning_runs,
};
use cdpr_sim::sweep::ParamRange;
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `benchmark`.
#[derive(Args)]
pub struct BenchmarkArgs {
    /// Laws, comma-separated (default every law: aan, pd, adaptive, error_learning,
    /// path_tunnel, weight_support, force_field, minimal_aan).
    #[arg(long, value_name = "LIST")]
    laws: Option<String>,
    /// Subjects, comma-separated: `able` (always run: the summary rows are its), `resisting`
    /// (opposes 10% of the desired wrench; run once, it has no ability), `recorded` (a
    /// recorded wrench, `--recording`, scaled by each ability).
    #[arg(long, value_name = "LIST", default_value = "able")]
    subjects: String,
    /// The recorded subject's wrench: a CSV file `t,fx,fy,mz` of one gait cycle (s, N, N,
    /// N m), e.g. examples/recorded-subject.csv.
    #[arg(long, value_name = "FILE")]
    recording: Option<PathBuf>,
    /// The abilities of the able and recorded subjects, START:STOP:COUNT.
    #[arg(long, value_name = "RANGE", default_value = "0:1:11")]
    abilities: String,
    /// Noise seeds A:B (inclusive): each draws camera noise (1 mm, 2 mrad, 5 mm/s); without
    /// it every run is noise-free.
    #[arg(long, value_name = "A:B")]
    seeds: Option<String>,
    /// The scenario every run starts from (a file or a built-in name): its robot, gait,
    /// gains, supervisor, faults and each law's `[controller.<law>]` settings; the benchmark
    /// sets the law, the subject, the cycles and zero initial weights. Default sim2.
    #[arg(long, value_name = "FILE")]
    scenario: Option<String>,
    /// Gait cycles of each run, 1 to 50.
    #[arg(long, default_value_t = 5, value_name = "N")]
    cycles: u32,
    /// The RMS position error (m) every law is tuned to stay within, and each run judged
    /// against (default the dead-zone width).
    #[arg(long, value_name = "M", default_value_t = ERROR_LIMIT_M)]
    error_limit: f64,
    /// Tuning runs per law, subject and ability (every law the same; docs/laws.md, "Tuning").
    #[arg(long, value_name = "N", default_value_t = DEFAULT_BUDGET)]
    budget: usize,
    /// Run every law with its scenario's settings instead of tuning it (a fast, untuned table).
    #[arg(long)]
    no_tune: bool,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "results/benchmark")]
    out: PathBuf,
}

fn tuning(a: &BenchmarkArgs) -> Result<Tuning> {
    let t = Tuning {
        error_limit: a.error_limit,
        budget: a.budget,
    };
    if let Err(e) = (Tuning { budget: 1, ..t }).check() {
        anyhow::bail!("--error-limit {e}");
    }
    if !a.no_tune {
        t.check().map_err(|e| anyhow::anyhow!("--budget {e}"))?;
    }
    Ok(t)
}

fn plan(a: &BenchmarkArgs) -> Result<BenchmarkPlan> {
    let list = |s: &str| -> Vec<String> {
        s.split(',')
            .map(str::trim)
            .filter(|n| !n.is_empty())
            .map(str::to_string)
            .collect()
    };
    let laws = a.laws.as_deref().map(list);
    let range = ParamRange::parse(&format!("subject.ability={}", a.abilities))
        .map_err(|e| anyhow::anyhow!("--abilities {}: {e}", a.abilities))?;
    let seeds: Vec<u64> = match &a.seeds {
        None => Vec::new(),
        Some(s) => crate::commands::sim::parse_seeds(s)?.collect(),
    };
    let mut plan = BenchmarkPlan::from_names(
        laws.as_deref(),
        &list(&a.subjects),
        a.recording.as_deref(),
        range.values(),
        seeds,
        a.cycles,
    )
    .map_err(|e| match e.argument {
        PlanArgument::Plan => anyhow::anyhow!("{e}"),
        arg => anyhow::anyhow!("--{}: {e}", arg.name()),
    })?;
    if let Some(name) = &a.scenario {
        let base = cdpr_sim::Scenario::resolve(name)
            .map_err(|e| anyhow::anyhow!("--scenario {name}: {e}"))?;
        plan.base = Some(base);
    }
    Ok(plan)
}

/// `cdpr-aan benchmark ...`.
pub fn benchmark(a: BenchmarkArgs) -> Result<()> {
    let plan = plan(&a)?;
    let tuning = tuning(&a)?;
    // every scenario checked before any file is touched
    for s in cdpr_sim::benchmark::scenarios(&plan)? {
        cdpr_sim::run::preflight(&s)?;
    }
    let started = Started::now();
    let folder = OutputFolder::begin(&a.out)?;
    let out = folder.path().to_path_buf();
    let (runs, rows, tuned) = if a.no_tune {
        let runs = run_count(&plan);
        let bar = crate::output::progress(runs as u64, "benchmark");
        let mut rows = run_benchmark(&plan, &|| bar.inc(1))?;
        bar.finish_and_clear();
        for r in &mut rows {
            if r.within_limit.is_some() {
                r.within_limit = Some(r.rms_error_m <= tuning.error_limit);
            }
        }
        (runs, rows, None)
    } else {
        let most = tuning_runs(&plan, &tuning)
            + if plan.seeds.is_empty() {
                0
            } else {
                run_count(&plan)
            };
        let bar = crate::output::progress(most as u64, "benchmark (tuning)");
        let count = std::sync::atomic::AtomicUsize::new(0);
        let (cells, rows) = tune_benchmark(&plan, &tuning, &|| {
            count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            bar.inc(1);
        })?;
        bar.finish_and_clear();
        super::benchmark_tuned::write(&out, &plan, &tuning, &cells)?;
        (count.into_inner(), rows, Some(cells))
    };
    let summary = summaries(&rows, &plan.laws);
    let ideal = ideal_rows(&plan)?;
    write_atomic(
        &out.join("leaderboard.csv"),
        csv(&rows, &summary, &ideal).as_bytes(),
    )?;
    write_atomic(
        &out.join("leaderboard.md"),
        markdown(
            &plan,
            &rows,
            &summary,
            &ideal,
            &tuning,
            tuned.as_deref(),
            runs,
            started.elapsed_s(),
        )
        .as_bytes(),
    )?;
    figures(&out, &plan, &rows, &summary, &ideal)?;
    manifest::write_study(
        &out,
        &started,
        serde_json::Map::from_iter([
            (
                "laws".to_string(),
                serde_json::json!(plan.laws.iter().map(|l| l.name()).collect::<Vec<_>>()),
            ),
            (
                "subjects".to_string(),
                serde_json::json!(plan.subjects.iter().map(|s| s.name()).collect::<Vec<_>>()),
            ),
            ("abilities".to_string(), serde_json::json!(plan.abilities)),
            ("seeds".to_string(), serde_json::json!(plan.seeds)),
            ("cycles".to_string(), serde_json::json!(plan.cycles)),
            (
                "scenario".to_string(),
                serde_json::json!(a.scenario.as_deref().unwrap_or("sim2")),
            ),
            ("summary".to_string(), serde_json::json!(summary)),
            ("ideal".to_string(), serde_json::json!(ideal)),
            (
                "tuning".to_string(),
                match &tuned {
                    Some(cells) => serde_json::json!({
                        "error_limit": tuning.error_limit,
                        "budget": tuning.budget,
                        "cells": cells,
                    }),
                    None => serde_json::json!(null),
                },
            ),
        ]),
    )?;
    folder.publish_unless_interrupted()?;
    print!("{}", table(&summary, &ideal, tuning.error_limit));
    println!(
        "{runs} runs in {:.1} s; leaderboard in {}",
        started.elapsed_s(),
        a.out.join("leaderboard.md").display()
    );
    Ok(())
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.digits$}"))
}

const CSV_HEADER: &str = "row,law,subject,ability,seed,status,effort_n_s,assistance_n_s,first_cycle_assistance_n_s,rms_error_m,max_error_m,cycles_to_converge,chatter,trip,fading,as_needed_index,crosses_pd,need_matching,need_ratio,need_rms_n,deficit_n_s,phase_assistance_n_s,within_limit";

/// A number for the CSV: empty when not measured.
fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        String::new()
    }
}

fn csv(rows: &[BenchmarkRow], summary: &[LawSummary], ideal: &[IdealRow]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for r in rows {
        let _ = write!(
            s,
            "run,{},{},{},{},{},{:?},{:?},{:?},{:?},{:?},{},{},{},,,",
            r.law,
            r.subject,
            if r.ability.is_nan() {
                String::new()
            } else {
                format!("{:?}", r.ability)
            },
            r.seed.map(|v| v.to_string()).unwrap_or_default(),
            r.failed.as_deref().map_or("ok".to_string(), |f| format!(
                "failed: {}",
                f.replace(',', ";")
            )),
            r.effort_n_s,
            r.assistance_n_s,
            r.first_assistance_n_s,
            r.rms_error_m,
            r.max_error_m,
            r.cycles_to_converge
                .map(|c| c.to_string())
                .unwrap_or_default(),
            r.chatter,
            r.trip.map_or("", |t| t.name()),
        );
        let _ = writeln!(
            s,
            ",{},{},{},{},{},{}",
            num(r.need.need_matching),
            num(r.need.need_ratio),
            num(r.need.need_rms_n),
            num(r.need.deficit_n_s),
            num(r.need.phase_assistance_n_s),
            r.within_limit.map(|w| w.to_string()).unwrap_or_default(),
        );
    }
    for r in ideal {
        let _ = writeln!(
            s,
            "ideal,ideal,able,{:?},,reference,,,,,,,,,,,,{},{},{},{},{},",
            r.ability,
            num(r.need.need_matching),
            num(r.need.need_ratio),
            num(r.need.need_rms_n),
            num(r.need.deficit_n_s),
            num(r.need.phase_assistance_n_s),
        );
    }
    for l in summary {
        let _ = write!(
            s,
            "summary,{},able,,,{} of {} ran,{:?},{:?},,{:?},{:?},{},{},{},{},{},{}",
            l.law,
            l.runs - l.failed,
            l.runs,
            l.effort_n_s,
            l.assistance_n_s,
            l.rms_error_m,
            l.max_error_m,
            l.cycles_to_converge
                .map(|c| format!("{c:?}"))
                .unwrap_or_default(),
            l.chatter,
            l.trips,
            l.fading.map(|c| format!("{c:?}")).unwrap_or_default(),
            l.as_needed_index
                .map(|c| format!("{c:?}"))
                .unwrap_or_default(),
            l.crosses_pd.label(),
        );
        let o = |v: Option<f64>| v.map(num).unwrap_or_default();
        let _ = writeln!(
            s,
            ",{},{},,,{},{} of {}",
            o(l.need_matching),
            o(l.need_ratio),
            o(l.phase_assistance_n_s),
            l.within_limit,
            l.runs
        );
    }
    s
}

/// The abilities as a short list (`0, 0.1`), or `-`.
fn abilities(v: &[f64]) -> String {
    if v.is_empty() {
        return "-".into();
    }
    v.iter()
        .map(|a| format!("{a}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The summary rows as a markdown table (also printed), the `ideal` reference last.
fn table(summary: &[LawSummary], ideal: &[IdealRow], limit: f64) -> String {
    let mut md = format!(
        "| law | need-matching | need ratio | assistance, phase-averaged (N s) | within {limit} m | failed at | as-needed index (old) | spends more than PD | effort (N s) | assistance beyond weight support (N s) | RMS error (m) | max error (m) | cycles to converge (not converged) | fading | chatter | trips |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for l in summary {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} of {} | {} | {} | {} | {:.2} | {:.3} | {:.4} | {:.4} | {} ({}) | {} | {} | {} |",
            l.law,
            opt(l.need_matching, 3),
            opt(l.need_ratio, 3),
            opt(l.phase_assistance_n_s, 3),
            l.within_limit,
            l.runs,
            abilities(&l.failed_at),
            opt(l.as_needed_index, 3),
            l.crosses_pd.label(),
            l.effort_n_s,
            l.assistance_n_s,
            l.rms_error_m,
            l.max_error_m,
            opt(l.cycles_to_converge, 1),
            l.not_converged,
            opt(l.fading, 2),
            l.chatter,
            l.trips,
        );
    }
    if !ideal.is_empty() {
        // over the abilities with a deficit (at ability 1 need-matching is undefined)
        let mean = |f: fn(&IdealRow) -> f64| {
            let v: Vec<f64> = ideal.iter().map(f).filter(|v| v.is_finite()).collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        let _ = writeln!(
            md,
            "| ideal | {:.3} | {:.3} | {:.3} | - | - | {} | - | - | - | - | - | - | - | - | - |",
            mean(|r| r.need.need_matching),
            mean(|r| r.need.need_ratio),
            mean(|r| r.need.phase_assistance_n_s),
            opt(ideal_index(ideal), 3),
        );
    }
    md
}

/// The error verdict and need-matching of every law at every ability (means over seeds).
fn verdicts(plan: &BenchmarkPlan, rows: &[BenchmarkRow], limit: f64) -> String {
    let mut md = String::from("| law |");
    for a in &plan.abilities {
        let _ = write!(md, " {a} |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(plan.abilities.len()));
    md.push('\n');
    for &law in &plan.laws {
        let _ = write!(md, "| {law} |");
        for &a in &plan.abilities {
            let mine: Vec<&BenchmarkRow> = rows
                .iter()
                .filter(|r| r.law == law && r.subject == "able" && (r.ability - a).abs() < 1e-9)
                .collect();
            if mine.iter().any(|r| r.failed.is_some()) || mine.is_empty() {
                md.push_str(" failed |");
                continue;
            }
            let n = mine.len() as f64;
            let need = mine.iter().map(|r| r.need.need_matching).sum::<f64>() / n;
            let rms = mine.iter().map(|r| r.rms_error_m).sum::<f64>() / n;
            let mark = if rms <= limit { "within" } else { "outside" };
            let need = if need.is_finite() {
                format!("{need:.2}")
            } else {
                "-".into() // no deficit (ability 1): need-matching undefined
            };
            let _ = write!(md, " {need}, {rms:.3} m {mark} |");
        }
        md.push('\n');
    }
    md
}

/// The other subjects' runs: a row per law and subject, means over the runs that ran.
fn other_subjects(plan: &BenchmarkPlan, rows: &[BenchmarkRow]) -> String {
    let mut md = String::from(
        "| law | subject | ran | effort (N s) | assistance beyond weight support (N s) | RMS error (m) | trips |\n|---|---|---|---|---|---|---|\n",
    );
    for &law in &plan.laws {
        for subject in plan.subjects.iter().filter(|s| s.name() != "able") {
            let mine: Vec<&BenchmarkRow> = rows
                .iter()
                .filter(|r| r.law == law && r.subject == subject.name())
                .collect();
            let ran: Vec<&&BenchmarkRow> = mine.iter().filter(|r| r.failed.is_none()).collect();
            let mean = |f: fn(&BenchmarkRow) -> f64| {
                (!ran.is_empty()).then(|| ran.iter().map(|r| f(r)).sum::<f64>() / ran.len() as f64)
            };
            let _ = writeln!(
                md,
                "| {law} | {} | {} of {} | {} | {} | {} | {} |",
                subject.name(),
                ran.len(),
                mine.len(),
                opt(mean(|r| r.effort_n_s), 2),
                opt(mean(|r| r.assistance_n_s), 3),
                opt(mean(|r| r.rms_error_m), 4),
                mine.iter().filter(|r| r.trip.is_some()).count()
            );
        }
    }
    md
}

#[allow(clippy::too_many_arguments)]
fn markdown(
    plan: &BenchmarkPlan,
    rows: &[BenchmarkRow],
    summary: &[LawSummary],
    ideal: &[IdealRow],
    tuning: &Tuning,
    tuned: Option<&[TunedCell]>,
    runs: usize,
    seconds: f64,
) -> String {
    let noise = if plan.seeds.is_empty() {
        "no measurement noise".to_string()
    } else {
        format!(
            "camera noise (1 mm, 2 mrad, 5 mm/s) from seeds {}..{}, the 5 ms e_ddot filter",
            plan.seeds[0],
            plan.seeds[plan.seeds.len() - 1]
        )
    };
    let common = summary.first().map_or(0, |l| l.common_abilities);
    let limit = tuning.error_limit;
    let how = match tuned {
        Some(_) => format!(
            "{} With seeds, each row is the tuned setting run under each seed.",
            super::benchmark_tuned::method(tuning)
        ),
        None => format!(
            "Tuning: none (`--no-tune`). Every law runs with its scenario's settings (docs/laws.md gives each one's defaults and source); the laws are not tuned to a common error limit. The error limit {limit} m is a verdict beside each run, not a target."
        ),
    };
    let mut md = format!(
        "# Benchmark of assistance laws\n\nEvery law on {}'s robot, gait, gains and supervisor, from nothing learned, an able subject at abilities {:?}, {} gait cycles a run, {noise}; {runs} runs in {seconds:.1} s.\n\n{how} Means are over the {common} abilities at which every law ran (its failed abilities named), and over seeds (docs/laws.md defines each column).\n\n",
        plan.base.as_ref().map_or("sim2", |b| b.name.as_str()),
        plan.abilities,
        plan.cycles,
    );
    md.push_str(&table(summary, ideal, limit));
    md.push_str(
        "\nNeed-matching and last-cycle RMS error by ability, against the error limit:\n\n",
    );
    md.push_str(&verdicts(plan, rows, limit));
    if let Some(cells) = tuned {
        md.push_str(&format!(
            "\nWhere each law's tuning met the error limit ({limit} m), by ability of the able subject:\n\n"
        ));
        md.push_str(&super::benchmark_tuned::table(plan, cells));
    }
    if plan.subjects.len() > 1 {
        md.push_str("\nThe other subjects (the resisting subject once a law; a recorded wrench over the same abilities), last cycle:\n\n");
        md.push_str(&other_subjects(plan, rows));
    }
    md.push_str("\n- need-matching: `1 - rms(A - D) / rms(D)` of the phase-averaged cables' force A against the subject's deficit D over the last half of the cycles (1: the deficit exactly, as the `ideal` row by construction; 0: as far from it as giving nothing).\n- need ratio: `sum A.D / sum |D|^2` (1: as much as the deficit along it; below 1 under-assists).\n- assistance, phase-averaged: the phase-binned mean force beyond weight support, integrated over a cycle (zero-mean noise averages out).\n- as-needed index (old): `1 - A(0.9) / A(0.1)`, A the last cycle's assistance beyond weight support; it rewards giving nothing to the able subject, even below the deficit.\n- spends more than PD: the ability below which the law's last-cycle effort exceeds the PD law's.\n- fading: last-cycle over first-cycle assistance, mean over the runs.\n\n![assistance against error, every law and ability](benchmark_pareto.png)\n\n![assistance against ability](benchmark_assistance.png)\n\n![effort against ability](benchmark_effort.png)\n\n![error against assistance](benchmark_error_assistance.png)\n\n![ranking](benchmark_ranking.png)\n\n`leaderboard.csv` has a row per run (law, subject, ability, seed), an `ideal` row per ability and a summary row per law.\n");
    md
}

fn per_ability(
    rows: &[BenchmarkRow],
    law: ControlLaw,
    abilities: &[f64],
    f: impl Fn(&BenchmarkRow) -> f64,
) -> Vec<(f64, f64)> {
    abilities
        .iter()
        .filter_map(|&a| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| {
                    r.law == law
                        && r.subject == "able"
                        && (r.ability - a).abs() < 1e-9
                        && r.failed.is_none()
                })
                .map(&f)
                .collect();
            (!v.is_empty()).then(|| (a, v.iter().sum::<f64>() / v.len() as f64))
        })
        .collect()
}

fn figures(
    dir: &Path,
    plan: &BenchmarkPlan,
    rows: &[BenchmarkRow],
    summary: &[LawSummary],
    ideal: &[IdealRow],
) -> Result<()> {
    let mut pareto = Chart::new(
        "Assistance against RMS error, every law and ability (the ideal's error is not simulated: 0)",
        "RMS position error, last cycle (m)",
        "assistance, phase-averaged (N s)",
    )
    .points_only();
    for &law in &plan.laws {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.law == law && r.subject == "able" && r.failed.is_none())
            .filter(|r| r.need.phase_assistance_n_s.is_finite())
            .map(|r| (r.rms_error_m, r.need.phase_assistance_n_s))
            .collect();
        pareto = pareto.line(law.name(), pts);
    }
    pareto = pareto.line(
        "ideal",
        ideal
            .iter()
            .map(|r| (0.0, r.need.phase_assistance_n_s))
            .collect(),
    );
    pareto.save(dir, "benchmark_pareto")?;
    let mut assistance = Chart::new(
        "Assistance beyond weight support, last cycle",
        "ability",
        "assistance (N s)",
    )
    .markers()
    .y_from_zero();
    let mut effort = Chart::new("Robot effort, last cycle", "ability", "effort (N s)")
        .markers()
        .y_from_zero();
    let mut error = Chart::new(
        "RMS error against assistance (every run of the able subject)",
        "assistance beyond weight support (N s)",
        "RMS position error (m)",
    )
    .points_only();
    for &law in &plan.laws {
        assistance = assistance.line(
            law.name(),
            per_ability(rows, law, &plan.abilities, |r| r.assistance_n_s),
        );
        effort = effort.line(
            law.name(),
            per_ability(rows, law, &plan.abilities, |r| r.effort_n_s),
        );
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.law == law && r.subject == "able" && r.failed.is_none())
            .map(|r| (r.assistance_n_s, r.rms_error_m))
            .collect();
        error = error.line(law.name(), pts);
    }
    assistance.save(dir, "benchmark_assistance")?;
    effort.save(dir, "benchmark_effort")?;
    error.save(dir, "benchmark_error_assistance")?;
    let mut ranked: Vec<&LawSummary> = summary.iter().collect();
    ranked.sort_by(|a, b| {
        b.need_matching
            .unwrap_or(f64::NEG_INFINITY)
            .total_cmp(&a.need_matching.unwrap_or(f64::NEG_INFINITY))
    });
    let mut ranking = Chart::new(
        "Need-matching over the abilities every law ran, by rank",
        "rank",
        "need-matching",
    )
    .points_only();
    for (k, l) in ranked.iter().enumerate() {
        if let Some(v) = l.need_matching {
            ranking = ranking.line(l.law.name(), vec![((k + 1) as f64, v)]);
        }
    }
    ranking.save(dir, "benchmark_ranking")
}
