//! `reproduce`: the paper's three runs, the ability sweep, every figure and the report of
//! its claims (the paper module judges them; this writes the folders).

use super::sim::{resolved_weights, simulate_into};
use crate::figures;
use crate::manifest::{self, Started};
use crate::output::{OutputFolder, ensure_dir, progress, write_atomic};
use crate::record::{RecordOptions, Recorder};
use crate::report;
use anyhow::Result;
use cdpr_sim::paper;
use cdpr_sim::run::RunSummary;
use cdpr_sim::{RunOptions, Scenario};
use clap::Args;
use indicatif::ProgressBar;
use std::path::PathBuf;

/// Arguments of `reproduce`.
#[derive(Args)]
pub struct ReproduceArgs {
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "results/paper")]
    out: PathBuf,
}

/// `cdpr-aan reproduce`: the paper module runs sim1 -> sim2, sim3 and the ability sweep and
/// judges the claims; this writes each run's folder, the figures and the report.
pub fn reproduce(args: ReproduceArgs) -> Result<()> {
    let target = &args.out;
    let started = Started::now();
    let folder = OutputFolder::begin(target)?;
    let out = &folder.path().to_path_buf();
    for name in paper::SCENARIOS {
        ensure_dir(&out.join(name))?;
    }
    let run_one = |s: &Scenario, options: &RunOptions| -> Result<(RunSummary, Recorder)> {
        // sim1 shows its progress; sim2 and sim3 then take well under a second together
        let bar = if s.name == "sim1" {
            // the recorder sets the length from the run's own period and dt when it begins
            progress(0, "sim1")
        } else {
            ProgressBar::hidden()
        };
        let options = resolved_weights(s, options)?;
        simulate_into(
            s,
            &out.join(&s.name),
            &options,
            &RecordOptions::FULL,
            &started,
            bar,
            None,
        )
    };
    let (rep, recs) = paper::Reproduction::run_with(&run_one)?;
    let peaks = crate::paper_rows::RunPeaks {
        max_w_norm: recs.iter().map(|r| r.max_w_norm).fold(0.0, f64::max),
        max_tau0: std::array::from_fn(|k| recs.iter().map(|r| r.max_tau0[k]).fold(0.0, f64::max)),
    };
    let [_, rec2, rec3] = recs;
    figures::dead_zone_figure(out)?;
    figures::effort_comparison(out, &rec2, &rec3)?;
    figures::path_comparison(out, &rec2, &rec3)?;
    let [s1, s2, s3] = &rep.sims;
    let top = serde_json::json!({
        "sim1": s1, "sim2": s2, "sim3": s3,
        "pd_to_aan_effort_ratio": rep.effort_ratio(),
        "paper_pd_to_aan_effort_ratio": paper::PAPER_EFFORT_RATIO,
        "claims": rep.claims(),
    });
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&top)?.as_bytes(),
    )?;
    let ability = rep.ability_sweep()?;
    report::ability_figures(out, &ability)?;
    crate::paper_rows::figures(out)?;
    write_atomic(
        &out.join("report.md"),
        report::with_docs_links(&report::render(&rep, &ability, &peaks), target).as_bytes(),
    )?;
    manifest::write_study(
        out,
        &started,
        serde_json::Map::from_iter([("runs".to_string(), serde_json::json!(paper::SCENARIOS))]),
    )?;
    folder.publish_unless_interrupted()?;
    println!("{}", report::claims_table(&rep));
    println!(
        "report, figures and data in {} ({:.1} s)",
        target.display(),
        started.elapsed_s()
    );
    Ok(())
}
