//! `study recovery`: a simulated patient who recovers over weeks, one short session a
//! visit, each resumed from the last one's final weights, recorded in a session store and
//! reported per law side by side.

use crate::commands::patients::{self, Recording};
use crate::commands::progress::{self, ProgressRow};
use crate::manifest::{self, Started};
use crate::output::{OutputFolder, ensure_dir, write_atomic};
use crate::record::RecordOptions;
use anyhow::{Context, Result, bail};
use cdpr_core::controller::ControlLaw;
use cdpr_core::math::{Real, Wrench};
use cdpr_sim::rng::Rng;
use cdpr_sim::{RunOptions, Scenario};
use cdpr_store::{Date, Store};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::ProgressBar;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Ability at the first visit.
pub const ABILITY_START: Real = 0.3;
/// Ability the recovery tends to.
pub const ABILITY_END: Real = 0.9;
/// Time constant of the recovery (days).
pub const RECOVERY_DAYS: Real = 14.0;
/// Standard deviation of the day-to-day variation of the ability.
pub const DAY_TO_DAY: Real = 0.03;
/// The first visit's date.
pub const FIRST_VISIT: &str = "2026-01-05";

/// `study` kinds.
#[derive(Subcommand)]
pub enum StudyKind {
    /// A simulated patient who recovers over weeks: one session a visit, three visits a
    /// week, each from the last session's final weights; a progress report per law.
    Recovery(RecoveryArgs),
}

/// Which laws the recovery study runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Laws {
    /// The AAN law (10).
    Aan,
    /// The PD-type law (23).
    Pd,
    /// Both, side by side.
    Both,
}

/// Arguments of `study recovery`.
#[derive(Args)]
pub struct RecoveryArgs {
    /// Sessions (visits, three a week), 3 to 300.
    #[arg(long, default_value_t = 24, value_name = "N")]
    sessions: u32,
    /// Control law.
    #[arg(long, value_enum, default_value = "both")]
    law: Laws,
    /// Seed of the day-to-day variation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Gait cycles of each session.
    #[arg(long, default_value_t = 3, value_name = "N")]
    cycles: u32,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "results/recovery")]
    out: PathBuf,
}

/// The day (from the first visit) of visit `k` (0-based): Monday, Wednesday, Friday.
pub fn visit_day(k: u32) -> i64 {
    7 * (k / 3) as i64 + [0, 2, 4][(k % 3) as usize]
}

/// The recovery curve: `a(d) = a_end - (a_end - a_start) exp(-d / tau)`.
pub fn recovery_curve(day: Real) -> Real {
    ABILITY_END - (ABILITY_END - ABILITY_START) * (-day / RECOVERY_DAYS).exp()
}

/// The patient's ability at each of `n` visits: the curve plus a day-to-day variation
/// (Gaussian, [`DAY_TO_DAY`], from `seed`), kept in [0, 1].
pub fn abilities(n: u32, seed: u64) -> Vec<Real> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|k| (recovery_curve(visit_day(k) as Real) + DAY_TO_DAY * rng.normal()).clamp(0.0, 1.0))
        .collect()
}

/// `cdpr-aan study ...`.
pub fn study(kind: StudyKind) -> Result<()> {
    match kind {
        StudyKind::Recovery(a) => recovery(a),
    }
}

/// The scenario of one visit: sim2's controller (rho = 0.1, the paper's raw `e_ddot`) with
/// `law`, an able subject of `ability`, `cycles` cycles.
fn visit_scenario(law: ControlLaw, ability: Real, cycles: u32, name: &str) -> Result<Scenario> {
    let base = Scenario::resolve("sim2")?;
    Ok(base.with_values(&[
        ("name".into(), toml::Value::String(name.into())),
        (
            "description".into(),
            toml::Value::String(format!(
                "recovery study visit, {} law, ability {ability:.3}",
                law.name()
            )),
        ),
        ("cycles".into(), toml::Value::Integer(cycles.into())),
        (
            "controller.law".into(),
            toml::Value::String(law.name().into()),
        ),
        (
            "controller.initial_weights".into(),
            toml::Value::String("zero".into()),
        ),
        ("subject.ability".into(), toml::Value::Float(ability)),
    ])?)
}

/// One law's visits, in order, each from the last one's final weights, recorded in `store`
/// (opened in this thread) for patient `patient`. Returns the progress rows.
fn run_law(
    store_path: &Path,
    dir: &Path,
    law: ControlLaw,
    abilities: &[Real],
    cycles: u32,
    bar: &ProgressBar,
) -> Result<Vec<ProgressRow>> {
    let patient = format!("recovery-{}", law.name());
    let mut store = Store::open(store_path)?;
    store.add_patient(
        &patient,
        &format!(
            "simulated: recovery curve {ABILITY_START} -> {ABILITY_END}, tau {RECOVERY_DAYS} days"
        ),
    )?;
    let first = Date::parse(FIRST_VISIT)?;
    let sessions = dir.join("sessions");
    ensure_dir(&sessions)?;
    let mut weights: Option<Vec<Wrench>> = None;
    for (k, &ability) in abilities.iter().enumerate() {
        let date = first.plus_days(visit_day(k as u32));
        let name = format!("visit{:02}", k + 1);
        let s = visit_scenario(law, ability, cycles, &name)?;
        // the first visit starts from zero, every later one from the last one's weights
        let resume = weights.is_some();
        let prepared = patients::prepare(&store, &patient, &s, resume, date)?;
        if let (Some(w), Some(stored)) = (&weights, &prepared.initial_weights) {
            debug_assert_eq!(w, stored);
        }
        let options = RunOptions {
            cycles: None,
            initial_weights: Some(
                prepared
                    .initial_weights
                    .clone()
                    .unwrap_or_else(|| vec![Wrench::zeros(); s.controller.config().neurons()]),
            ),
        };
        let folder = sessions.join(format!("{date}-{name}"));
        let (summary, rec) = crate::commands::sim::simulate_one(
            &prepared.scenario,
            &folder,
            &options,
            &RecordOptions::SUMMARY_ONLY,
            ProgressBar::hidden(),
            None,
        )
        .with_context(|| format!("{} law, visit {}", law.name(), k + 1))?;
        let recording = Recording {
            patient: &patient,
            date,
            source: "simulate",
            dt: s.simulation.dt,
            dead_zone: Some(&rec.dead_zone_s),
            limits: None,
            in_force: &prepared.in_force,
        };
        patients::record_folder(&mut store, &recording, &summary, &folder)?;
        weights = Some(summary.final_weights.clone());
        bar.inc(1);
    }
    let rows = progress::rows(&store, &patient)?;
    progress::write_report(dir, &patient, &rows)?;
    Ok(rows)
}

fn recovery(a: RecoveryArgs) -> Result<()> {
    if !(3..=300).contains(&a.sessions) {
        bail!(
            "--sessions {} is invalid: expected 3 to 300 visits",
            a.sessions
        );
    }
    if !(1..=20).contains(&a.cycles) {
        bail!(
            "--cycles {} is invalid: expected 1 to 20 gait cycles a session",
            a.cycles
        );
    }
    let laws: Vec<ControlLaw> = match a.law {
        Laws::Aan => vec![ControlLaw::Aan],
        Laws::Pd => vec![ControlLaw::Pd],
        Laws::Both => vec![ControlLaw::Aan, ControlLaw::Pd],
    };
    // the scenarios checked before any file is touched
    for &law in &laws {
        cdpr_sim::run::preflight(&visit_scenario(law, ABILITY_START, a.cycles, "visit01")?)?;
    }
    let ability = abilities(a.sessions, a.seed);
    let started = Started::now();
    let folder = OutputFolder::begin(&a.out)?;
    let out = folder.path().to_path_buf();
    let store_path = out.join("sessions.sqlite");
    // made once here, so the laws' threads only open it
    Store::open(&store_path)?;
    let bar = crate::output::progress(a.sessions as u64 * laws.len() as u64, "recovery");
    let results: Vec<Result<Vec<ProgressRow>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = laws
            .iter()
            .map(|&law| {
                let (out, store_path, ability, bar) = (&out, &store_path, &ability, &bar);
                scope.spawn(move || {
                    let dir = out.join(law.name());
                    ensure_dir(&dir)?;
                    run_law(store_path, &dir, law, ability, a.cycles, bar)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a law's thread panicked")))
            })
            .collect()
    });
    bar.finish_and_clear();
    let mut per_law = Vec::new();
    for (law, r) in laws.iter().zip(results) {
        per_law.push((law.name(), r?));
    }
    let series: Vec<(&str, &[ProgressRow])> =
        per_law.iter().map(|(l, r)| (*l, r.as_slice())).collect();
    progress::comparison_figures(&out, &series)?;
    let first = Date::parse(FIRST_VISIT)?;
    let mut csv = String::from("visit,date,day,ability");
    for (l, _) in &per_law {
        let _ = write!(
            csv,
            ",{l}_assistance_n_s,{l}_rms_position_error_m,{l}_nn_share"
        );
    }
    csv.push('\n');
    for (k, ab) in ability.iter().enumerate() {
        let day = visit_day(k as u32);
        let _ = write!(csv, "{},{},{day},{ab:?}", k + 1, first.plus_days(day));
        for (_, rows) in &per_law {
            let r = &rows[k];
            let _ = write!(
                csv,
                ",{:?},{:?},{}",
                r.assistance_n_s,
                r.rms_position_error_m,
                r.nn_share.map(|v| format!("{v:?}")).unwrap_or_default()
            );
        }
        csv.push('\n');
    }
    write_atomic(&out.join("recovery.csv"), csv.as_bytes())?;
    let report = render(&a, &ability, &per_law);
    write_atomic(&out.join("report.md"), report.as_bytes())?;
    manifest::write_study(
        &out,
        &started,
        serde_json::Map::from_iter([
            ("sessions".to_string(), serde_json::json!(a.sessions)),
            (
                "cycles_per_session".to_string(),
                serde_json::json!(a.cycles),
            ),
            ("seed".to_string(), serde_json::json!(a.seed)),
            (
                "laws".to_string(),
                serde_json::json!(per_law.iter().map(|(l, _)| *l).collect::<Vec<_>>()),
            ),
        ]),
    )?;
    folder.publish_unless_interrupted()?;
    for (l, rows) in &per_law {
        let (f, z) = (&rows[0], &rows[rows.len() - 1]);
        println!(
            "{l:>3}: assistance beyond weight support {:.3} -> {:.3} N s per cycle, RMS error {:.4} -> {:.4} m over {} sessions",
            f.assistance_n_s,
            z.assistance_n_s,
            f.rms_position_error_m,
            z.rms_position_error_m,
            rows.len()
        );
    }
    println!(
        "report in {} ({:.1} s)",
        a.out.join("report.md").display(),
        started.elapsed_s()
    );
    Ok(())
}

fn render(a: &RecoveryArgs, ability: &[Real], per_law: &[(&str, Vec<ProgressRow>)]) -> String {
    let weeks = visit_day(a.sessions - 1) as f64 / 7.0;
    let mut md = format!(
        "# Recovery study\n\nA simulated patient visits three times a week (Monday, Wednesday, Friday) for {weeks:.1} weeks, {} visits from {FIRST_VISIT}. Their ability (the `able` subject's `beta`: the fraction of the gait they produce themselves) follows\n\n    a(d) = {ABILITY_END} - ({ABILITY_END} - {ABILITY_START}) exp(-d / {RECOVERY_DAYS} days)\n\nplus a day-to-day variation, Gaussian with standard deviation {DAY_TO_DAY} (seed {}), kept in [0, 1]. Each visit is one session of {} gait cycles of sim2's controller (rho = 0.1) and gait, recorded in `sessions.sqlite`; every session after the first starts from the final weights of the one before (`--resume`).\n\n",
        a.sessions, a.seed, a.cycles
    );
    md.push_str("| law | assistance, first visit (N s/cycle) | last visit | trend per week (95% interval) | RMS error first (m) | last |\n|---|---|---|---|---|---|\n");
    for (l, rows) in per_law {
        let first = Date::parse(FIRST_VISIT).unwrap_or(Date::today());
        let points: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r.day(first), r.assistance_n_s))
            .collect();
        let trend = progress::Trend::fit(&points).map_or("-".to_string(), |t| {
            let (w, hw) = t.per_week();
            format!("{w:+.3} ({:+.3} to {:+.3})", w - hw, w + hw)
        });
        let (f, z) = (&rows[0], &rows[rows.len() - 1]);
        let _ = writeln!(
            md,
            "| {l} | {:.3} | {:.3} | {trend} | {:.4} | {:.4} |",
            f.assistance_n_s, z.assistance_n_s, f.rms_position_error_m, z.rms_position_error_m
        );
    }
    let _ = writeln!(
        md,
        "\nAbility at the first visit {:.3}, at the last {:.3}.\n",
        ability.first().copied().unwrap_or_default(),
        ability.last().copied().unwrap_or_default()
    );
    md.push_str("![assistance by law](progress_assistance_by_law.png)\n\n![RMS error by law](progress_rms_error_by_law.png)\n\n![network share by law](progress_nn_share_by_law.png)\n\n");
    for (l, _) in per_law {
        let _ = writeln!(
            md,
            "Each law's own report: [{l}/progress.md]({l}/progress.md).\n"
        );
    }
    md.push_str("`recovery.csv` has one row a visit: the ability and each law's assistance beyond weight support, RMS error and network share.\n");
    md
}
