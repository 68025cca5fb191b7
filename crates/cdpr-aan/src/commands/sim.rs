//! `simulate` and `reproduce`.

use crate::figures;
use crate::manifest::{self, Started};
use crate::output::{OutputFolder, progress, write_atomic};
use crate::record::{RecordOptions, Recorder};
use crate::view::{Live, LiveObserver};
use anyhow::{Context, Result, bail};
use cdpr_core::controller::ControlLaw;
use cdpr_sim::run::{Resolved, RunSummary, run_resolved};
use cdpr_sim::{RunOptions, Scenario, weights};
use clap::Args;
use indicatif::ProgressBar;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Arguments of `simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    /// Scenarios: built-in names (sim1, sim2, sim3) or TOML files. Several run in parallel.
    #[arg(required = true, value_name = "SCENARIO")]
    scenarios: Vec<String>,
    /// Output folder (default results/<name>; with several scenarios, <DIR>/<name>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Number of gait cycles instead of the scenario's.
    #[arg(long, value_name = "N")]
    cycles: Option<u32>,
    /// Control law instead of the scenario's `controller.law`: aan, pd, adaptive,
    /// error_learning, path_tunnel or weight_support (docs/laws.md).
    #[arg(long, value_name = "LAW", value_parser = parse_law)]
    law: Option<ControlLaw>,
    /// Write only summary.json, weights.csv and what re-makes them (no time series, no figures).
    #[arg(long)]
    summary_only: bool,
    /// Write every K-th control period to the time series (figures and metrics still use
    /// every period).
    #[arg(long, value_name = "K", default_value_t = 1)]
    record_every: u64,
    /// Write the time series gzip-compressed, as timeseries.csv.gz (pandas reads it as is).
    #[arg(long)]
    compress: bool,
    /// Show the run live in the browser at http://127.0.0.1:PORT/?live; the run is paced
    /// to real time (one scenario only).
    #[arg(long, value_name = "PORT")]
    view: Option<u16>,
    /// Run each scenario once per fault seed in A:B (inclusive), e.g. 1:100, named <name>-seed<k>.
    #[arg(long, value_name = "A:B")]
    seeds: Option<String>,
    /// Worker threads for batches (default: every core).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Record the run as a session of this patient in the session store (one scenario,
    /// no --seeds); the patient's therapist limits are applied first.
    #[arg(long, value_name = "ID")]
    patient: Option<String>,
    /// The session's date, YYYY-MM-DD (default today, UTC), with --patient.
    #[arg(long, value_name = "DATE", requires = "patient")]
    date: Option<String>,
    /// Start from the final weights of the patient's last completed session (same robot
    /// and law, weights within W_max), with --patient.
    #[arg(long, requires = "patient")]
    resume: bool,
    #[command(flatten)]
    db: super::db::DbArgs,
}

/// Runs one scenario into the results folder `dir`, atomically: the files are written into
/// a locked staging folder beside it, which replaces `dir` only when complete, so an
/// interruption or a failure leaves the previous complete folder. A run that failed midway
/// is published (its summary says so) and then reported as an error.
pub fn simulate_one(
    scenario: &Scenario,
    dir: &Path,
    options: &RunOptions,
    record: &RecordOptions,
    bar: ProgressBar,
    live: Option<&Live>,
) -> Result<(RunSummary, Recorder)> {
    simulate_marked(scenario, dir, options, record, bar, live, None)
}

/// [`simulate_one`], with `mark` (a patient's session: [`crate::output::SESSION_MARK`]'s
/// text) written into the folder before it is published, so the folder says it is
/// recorded and no command replaces it.
pub fn simulate_marked(
    scenario: &Scenario,
    dir: &Path,
    options: &RunOptions,
    record: &RecordOptions,
    bar: ProgressBar,
    live: Option<&Live>,
    mark: Option<&str>,
) -> Result<(RunSummary, Recorder)> {
    // every check before any file is touched, and the initial weights resolved once
    let context = || format!("scenario `{}`", scenario.name);
    cdpr_sim::run::preflight(scenario).with_context(context)?;
    let options = resolved_weights(scenario, options).with_context(context)?;
    let started = Started::now();
    let folder = OutputFolder::begin(dir)?;
    let result = simulate_into(
        scenario,
        folder.path(),
        &options,
        record,
        &started,
        bar,
        live,
    );
    if crate::output::interrupted() {
        // the interruption, not the error it caused in the run
        return Err(folder.unchanged());
    }
    let (summary, rec) = result?;
    if let Some(mark) = mark {
        write_atomic(
            &folder.path().join(crate::output::SESSION_MARK),
            mark.as_bytes(),
        )?;
    }
    folder.publish()?;
    if !summary.complete {
        bail!(
            "scenario `{}` stopped early: {} (its files are in {})",
            scenario.name,
            summary.error.clone().unwrap_or_default(),
            dir.display()
        );
    }
    Ok((summary, rec))
}

/// `options` with the initial weights resolved (a file read, or another scenario run), so a
/// batch resolves them once and the folder can store them.
pub(super) fn resolved_weights(scenario: &Scenario, options: &RunOptions) -> Result<RunOptions> {
    if options.initial_weights.is_some() {
        return Ok(options.clone());
    }
    let neurons = scenario.controller.config().neurons();
    Ok(RunOptions {
        cycles: options.cycles,
        initial_weights: Some(cdpr_sim::run::initial_weights(scenario, neurons, 0)?),
    })
}

/// Runs one scenario and writes its files into the existing folder `dir`: the time series
/// and figures as `record` says, `summary.json`, `weights.csv`, and what re-makes them
/// (`scenario.toml`, `robot.toml`, `manifest.json`).
pub(super) fn simulate_into(
    scenario: &Scenario,
    dir: &Path,
    options: &RunOptions,
    record: &RecordOptions,
    started: &Started,
    bar: ProgressBar,
    live: Option<&Live>,
) -> Result<(RunSummary, Recorder)> {
    let cycles = options.cycles.unwrap_or(scenario.cycles);
    manifest::write_scenario(dir, scenario, cycles, options.initial_weights.as_deref())?;
    let mut rec = Recorder::new(dir, *record, bar)?;
    let context = || format!("scenario `{}`", scenario.name);
    let resolved =
        Resolved::load(scenario, options.initial_weights.clone()).with_context(context)?;
    let summary = match live {
        Some(live) => run_resolved(
            &resolved,
            options.cycles,
            &mut LiveObserver::new(&mut rec, live.clone()),
        ),
        None => run_resolved(&resolved, options.cycles, &mut rec),
    }
    .with_context(context)?;
    let mut summary = summary;
    if record.dead_zone_m != cdpr_sim::metrics::DEAD_ZONE_M {
        // a patient's dead zone: convergence into their tunnel
        summary.convergence =
            cdpr_sim::metrics::Convergence::within(&summary.cycles, record.dead_zone_m);
    }
    if let Some(live) = live {
        live.finish(&serde_json::to_value(&summary)?);
    }
    rec.finish()?;
    if scenario.sensors.record {
        // the same run again (deterministic), read through the sensors
        let samples =
            cdpr_sim::calibration::record(&resolved, options.cycles).with_context(context)?;
        write_atomic(
            &dir.join("sensors.csv"),
            sensors_csv(&samples, resolved.robot.cables.len()).as_bytes(),
        )?;
    }
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    write_atomic(
        &dir.join("weights.csv"),
        weights::to_csv(&summary.final_weights).as_bytes(),
    )?;
    if record.figures && !rec.last_cycle.is_empty() {
        let robot = &resolved.robot;
        let note = summary
            .supervisor
            .trip_phrase()
            .or_else(|| (!summary.complete).then(|| "the run stopped early".to_string()));
        let ctx = figures::RunContext {
            name: &scenario.name,
            tension_limits: (robot.tension_min, robot.tension_max),
            note,
        };
        figures::run_figures(dir, &ctx, &rec)?;
    }
    manifest::write_run(dir, started, scenario, record, summary.cables)?;
    Ok((summary, rec))
}

/// `sensors.csv`: the header and one row per period.
pub fn sensors_csv(samples: &[cdpr_sim::calibration::SensorSample], cables: usize) -> String {
    let mut text = cdpr_sim::calibration::csv_header(cables);
    text.push('\n');
    for s in samples {
        text.push_str(&cdpr_sim::calibration::csv_row(s, cables));
        text.push('\n');
    }
    text
}

pub fn parse_seeds(s: &str) -> Result<std::ops::RangeInclusive<u64>> {
    let (a, b) = s
        .split_once(':')
        .with_context(|| format!("--seeds `{s}` must be A:B, e.g. 1:100"))?;
    let (a, b): (u64, u64) = (
        a.trim()
            .parse()
            .with_context(|| format!("--seeds `{s}`: `{a}` is not a whole number"))?,
        b.trim()
            .parse()
            .with_context(|| format!("--seeds `{s}`: `{b}` is not a whole number"))?,
    );
    if b < a {
        bail!("--seeds `{s}`: the end is before the start");
    }
    if b - a >= super::MAX_RUNS as u64 {
        bail!(
            "--seeds `{s}` asks for {} runs, more than the {} a batch may have",
            (b - a).saturating_add(1),
            super::MAX_RUNS
        );
    }
    Ok(a..=b)
}

/// A law by its file name (`--law`).
pub fn parse_law(name: &str) -> Result<ControlLaw, String> {
    ControlLaw::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = ControlLaw::ALL.iter().map(|l| l.name()).collect();
        format!(
            "`{name}` is not a control law: expected one of {}",
            names.join(", ")
        )
    })
}

/// `cdpr-aan simulate ...`.
pub fn simulate(args: SimulateArgs) -> Result<()> {
    if args.cycles == Some(0) {
        bail!("--cycles 0 is invalid: expected at least 1 gait cycle");
    }
    if args.record_every == 0 {
        bail!("--record-every 0 is invalid: expected 1 (every period) or more");
    }
    let record = if args.summary_only {
        RecordOptions::SUMMARY_ONLY
    } else {
        RecordOptions {
            timeseries: true,
            figures: true,
            every: args.record_every,
            compress: args.compress,
            dead_zone_m: cdpr_sim::metrics::DEAD_ZONE_M,
        }
    };
    if let Some(patient) = &args.patient {
        return simulate_session(&args, patient, record);
    }
    let seeds = args.seeds.as_deref().map(parse_seeds).transpose()?;
    let plain = RunOptions {
        cycles: args.cycles,
        initial_weights: None,
    };
    // every scenario checked, and its initial weights resolved once for all its seeds
    let mut runs: Vec<(Scenario, RunOptions)> = Vec::new();
    // each run's scenario and seed when it is one of --seeds
    let mut seeded: Vec<Option<(String, u64)>> = Vec::new();
    for name in &args.scenarios {
        let mut s = Scenario::resolve(name)?;
        if let Some(law) = args.law {
            s.controller.law = law;
        }
        let context = || format!("scenario `{}`", s.name);
        cdpr_sim::run::preflight(&s).with_context(context)?;
        let options = resolved_weights(&s, &plain).with_context(context)?;
        match &seeds {
            None => {
                runs.push((s, options));
                seeded.push(None);
            }
            Some(range) => {
                if !s.faults.is_random() {
                    eprintln!(
                        "warning: scenario `{}` has nothing random (no measurement noise, drops or anchor_error): every seed gives the same run (see examples/sim1-noisy.toml)",
                        s.name
                    );
                }
                for seed in range.clone() {
                    let mut r = s.clone();
                    r.faults.seed = seed;
                    r.name = format!("{}-seed{seed}", s.name);
                    runs.push((r, options.clone()));
                    seeded.push(Some((s.name.clone(), seed)));
                }
            }
        }
    }
    if args.view.is_some() && runs.len() > 1 {
        bail!("--view shows one run: give one scenario and no --seeds");
    }
    let mut names = std::collections::BTreeSet::new();
    for (r, _) in &runs {
        if !names.insert(r.name.as_str()) {
            bail!(
                "two scenarios of this batch are named `{}`: they would write the same folder (give one another `name`)",
                r.name
            );
        }
    }
    if let [(s, options)] = runs.as_slice() {
        let dir = args
            .out
            .clone()
            .unwrap_or_else(|| crate::output::default_out(&s.name));
        crate::output::check_target(&dir)?;
        let total = (options.cycles.unwrap_or(s.cycles) as f64 * s.trajectory()?.period()
            / s.simulation.dt)
            .round() as u64;
        let live = match args.view {
            Some(port) => Some(crate::view::start_live(
                port,
                &s.name,
                &cdpr_sim::run::robot_file(s)?,
            )?),
            None => None,
        };
        let (summary, _) = simulate_one(
            s,
            &dir,
            options,
            &record,
            progress(total, "simulate"),
            live.as_ref(),
        )?;
        print_summary(&summary, &dir);
        return Ok(());
    }
    let base = args.out.clone().unwrap_or_else(|| PathBuf::from("results"));
    // every folder of the batch is checked before the first run
    if base.exists() && !base.is_dir() {
        bail!(
            "--out {} is an existing file, not a folder for the batch's runs (nothing was touched)",
            base.display()
        );
    }
    for (s, _) in &runs {
        crate::output::check_target(&base.join(&s.name))?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(super::jobs(args.jobs)?)
        .build()?;
    let bar = progress(runs.len() as u64, "batch");
    let results: Vec<Result<RunSummary>> = pool.install(|| {
        runs.par_iter()
            .map(|(s, options)| {
                let r = simulate_one(
                    s,
                    &base.join(&s.name),
                    options,
                    &record,
                    ProgressBar::hidden(),
                    None,
                )
                .map(|(s, _)| s);
                bar.inc(1);
                r
            })
            .collect()
    });
    bar.finish_and_clear();
    let mut failed = 0;
    for (((s, _), r), seed) in runs.iter().zip(&results).zip(&seeded) {
        match r {
            // a seed's run is in the summary across seeds (and its own summary.json)
            Ok(_) if seed.is_some() => {}
            Ok(sum) => {
                let last = sum.last_cycle().cloned().unwrap_or_default();
                let sup = &sum.supervisor;
                // a tripped run's last cycle is the hold's, not the controller's: say so
                let held = sup
                    .trip_phrase()
                    .map(|trip| format!(", {trip}"))
                    .unwrap_or_default();
                let chatter = if sum.chatter.cycles.is_empty() {
                    ""
                } else {
                    ", chatters"
                };
                println!(
                    "{:24} rms error {:.4} m, effort {:.3} N s, |W| {:.3}{held}{chatter}",
                    s.name, last.rms_position_error_m, last.effort_integral, last.final_w_hat_norm
                );
                warn_chatter(sum);
            }
            Err(e) => {
                failed += 1;
                println!("{:24} FAILED: {e:#}", s.name);
            }
        }
    }
    super::seeds::report(&base, &seeded, &results)?;
    println!(
        "{} runs, {failed} failed; results in {}",
        runs.len(),
        base.display()
    );
    if failed > 0 {
        bail!("{failed} of {} runs failed", runs.len());
    }
    Ok(())
}

/// `simulate --patient ID`: one scenario, the patient's limits applied, resumed from their
/// last session with `--resume`, recorded in the session store once its folder is published.
fn simulate_session(args: &SimulateArgs, patient: &str, record: RecordOptions) -> Result<()> {
    use super::patients;
    if args.scenarios.len() != 1 || args.seeds.is_some() {
        bail!("--patient records one session: give one scenario and no --seeds");
    }
    if args.view.is_some() {
        bail!(
            "--patient and --view together are not supported: record the session, then `cdpr-aan view` its folder"
        );
    }
    cdpr_store::check_patient_id(patient)?;
    let today = cdpr_store::Date::today();
    let date = match &args.date {
        Some(d) => {
            let d = cdpr_store::Date::parse(d)?;
            d.check_session(today)?;
            d
        }
        None => today,
    };
    // every check before any file is touched: the store, the patient, the limits, --resume
    let mut store = args.db.open_existing()?;
    let mut base = Scenario::resolve(&args.scenarios[0])?;
    if let Some(law) = args.law {
        base.controller.law = law;
    }
    let prepared = patients::prepare(&store, patient, &base, args.resume, date)?;
    let s = &prepared.scenario;
    let context = || format!("scenario `{}`", s.name);
    cdpr_sim::run::preflight(s).with_context(context)?;
    let options = RunOptions {
        cycles: args.cycles,
        initial_weights: prepared.initial_weights.clone(),
    };
    let options = resolved_weights(s, &options).with_context(context)?;
    let dir = match &args.out {
        Some(out) => out.clone(),
        None => default_session_folder(&store, patient, date)?,
    };
    crate::output::check_target(&dir)?;
    if let Some(note) = &prepared.fresh_start {
        eprintln!("note: {note}");
    }
    let total = (options.cycles.unwrap_or(s.cycles) as f64 * s.trajectory()?.period()
        / s.simulation.dt)
        .round() as u64;
    let record = RecordOptions {
        dead_zone_m: prepared.dead_zone_m,
        ..record
    };
    let mark = serde_json::json!({
        "tool": "cdpr-aan",
        "patient": patient,
        "date": date.to_string(),
        "store": std::path::absolute(store.path()).unwrap_or_else(|_| store.path().to_path_buf()),
        "limits_in_force": patients::in_force_json(&prepared.in_force),
        "resumed_from": prepared.resumed_from.as_ref().map(|(n, d)| serde_json::json!({"session": n, "date": d})),
        "fresh_start": prepared.fresh_start,
        "dead_zone_m": prepared.dead_zone_m,
    });
    let (summary, rec) = simulate_marked(
        s,
        &dir,
        &options,
        &record,
        progress(total, "simulate"),
        None,
        Some(&serde_json::to_string_pretty(&mark)?),
    )?;
    let recording = patients::Recording {
        patient,
        date,
        source: "simulate",
        dt: s.simulation.dt,
        dead_zone: Some(&rec.dead_zone_s),
        limits: prepared.limits.as_ref(),
        in_force: &prepared.in_force,
    };
    let number = patients::record_folder(&mut store, &recording, &summary, &dir)?;
    print_summary(&summary, &dir);
    let resumed = match (&prepared.resumed_from, &prepared.fresh_start) {
        (Some((n, d)), _) => format!(", resumed from session {n} of {d}"),
        (None, Some(_)) => ", from zero weights (no earlier session to resume)".into(),
        (None, None) => String::new(),
    };
    let limits = if prepared.in_force.is_empty() {
        String::new()
    } else {
        format!(
            ", limits: {}",
            patients::describe_in_force(&prepared.in_force)
        )
    };
    println!(
        "session {number} of patient {patient} on {date} recorded in {}{resumed}{limits}",
        store.path().display()
    );
    Ok(())
}

/// A patient's default session folder: `results/sessions/<ID>/<date>-<k>`, `k` the first
/// number from one more than the patient's sessions of that date whose folder is free, so
/// two sessions of a day never share one.
fn default_session_folder(
    store: &cdpr_store::Store,
    patient: &str,
    date: cdpr_store::Date,
) -> Result<PathBuf> {
    let day = date.to_string();
    let that_day = store
        .sessions(patient)?
        .iter()
        .filter(|s| s.data.date == day)
        .count();
    let base = PathBuf::from("results").join("sessions").join(patient);
    (that_day + 1..that_day + 10_000)
        .map(|k| base.join(format!("{day}-{k}")))
        .find(|p| std::fs::symlink_metadata(p).is_err())
        .with_context(|| format!("no free session folder in {}", base.display()))
}

fn print_summary(s: &RunSummary, dir: &Path) {
    println!(
        "scenario {} ({} cycles{})",
        s.scenario,
        s.cycles.len(),
        if s.complete { "" } else { ", incomplete" }
    );
    println!(
        "{:>5} {:>11} {:>11} {:>11} {:>11} {:>10} {:>10} {:>8} {:>8} {:>9} {:>8}",
        "cycle",
        "effort N s",
        "assist N s",
        "nn N s",
        "subject N s",
        "rms e m",
        "max e m",
        "min tau",
        "max tau",
        "p99 N/ms",
        "|W|"
    );
    for c in &s.cycles {
        println!(
            "{:>5} {:>11.3} {:>11.3} {:>11.3} {:>11.3} {:>10.5} {:>10.5} {:>8.2} {:>8.2} {:>9.3} {:>8.3}{}",
            c.cycle,
            c.effort_integral,
            c.assistance_integral,
            c.nn_effort_integral,
            c.subject_effort_integral,
            c.rms_position_error_m,
            c.max_position_error_m,
            c.min_tension_n,
            c.max_tension_n,
            c.p99_tension_rate_n_per_ms,
            c.final_w_hat_norm,
            if c.chatter { "  chatter" } else { "" }
        );
    }
    let conv = &s.convergence;
    match (
        conv.cycles_to_converge,
        conv.asymptotic_rms_position_error_m,
    ) {
        (Some(c), Some(e)) => println!(
            "converged: RMS error inside the {} m tunnel from cycle {c} on; asymptotic RMS error {e:.5} m",
            conv.tunnel_m
        ),
        (None, Some(e)) => println!(
            "not converged: the last cycle's RMS error is outside the {} m tunnel; asymptotic RMS error {e:.5} m",
            conv.tunnel_m
        ),
        _ => {}
    }
    match s.supervisor.trip_phrase() {
        Some(trip) => println!("{trip}"),
        None => println!("supervisor: {}", s.supervisor.state_name()),
    }
    warn_chatter(s);
    println!("files in {}", dir.display());
}

/// The chatter warning of a run, on standard error.
fn warn_chatter(s: &RunSummary) {
    if let Some(w) = &s.chatter.warning {
        eprintln!("warning: {}: {w}", s.scenario);
    }
}
