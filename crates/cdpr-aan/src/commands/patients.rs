//! `patients`: the session store's patients, their limits (set and unset one at a time),
//! export and deletion. What `simulate --patient` and `serve --patient` do with the store
//! is in `session` (re-exported here).

use crate::commands::db::DbArgs;
use crate::commands::session::{check_ranges, describe};
use anyhow::{Result, bail};
use cdpr_core::math::Short;
use cdpr_store::{Date, LimitName, Limits, Store};
use clap::{Args, Subcommand};
use std::path::PathBuf;

pub use crate::commands::session::{
    Recording, describe_in_force, in_force_json, prepare, record_folder,
};

/// `patients` subcommands.
#[derive(Subcommand)]
pub enum PatientsAction {
    /// Add a patient by a pseudonymous ID (letters, digits, '-', '_'; never a name).
    Add {
        /// The ID, e.g. P017 or site2-017: a code with at least one digit, no first name
        /// and no date (docs/sessions.md, "Why no names").
        id: String,
        /// Accept an ID that breaks the code rule (a site's own scheme); its characters are
        /// still checked.
        #[arg(long)]
        allow_id: bool,
        /// A note (no names or other identifying details).
        #[arg(long, value_name = "TEXT", default_value = "")]
        note: String,
        #[command(flatten)]
        db: DbArgs,
    },
    /// List the patients with their number of sessions and last date.
    List {
        #[command(flatten)]
        db: DbArgs,
    },
    /// A patient's sessions, limits and last weights.
    Show {
        /// The patient.
        id: String,
        #[command(flatten)]
        db: DbArgs,
    },
    /// Show the patient's limits, or set or unset them one at a time (with --by): applied to
    /// every later session; the limits not named are kept.
    Limits(LimitsArgs),
    /// Write every session of the patient as CSV and JSON into a folder.
    Export {
        /// The patient.
        id: String,
        /// Output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        #[command(flatten)]
        db: DbArgs,
    },
    /// Delete the patient and every row of theirs, then reclaim the space.
    Delete {
        /// The patient.
        id: String,
        /// Confirm: the rows are gone for good (run folders on disk are left alone).
        #[arg(long)]
        yes: bool,
        #[command(flatten)]
        db: DbArgs,
    },
}

/// Arguments of `patients limits`.
#[derive(Args)]
pub struct LimitsArgs {
    /// The patient.
    id: String,
    /// Gait-cycle period (s), 2 to 10: sets `trajectory.period`.
    #[arg(long, value_name = "S")]
    gait_period: Option<f64>,
    /// Dead-zone width (m), 0.01 to 0.15: the error the controller leaves to the patient
    /// (sets `controller.gamma`; the paper's 120 1/m^3 is 0.05 m).
    #[arg(long, value_name = "M")]
    dead_zone_width: Option<f64>,
    /// Cap (N) on the assistance wrench beyond weight support, 0.1 to 500.
    #[arg(long, value_name = "N")]
    assistance_cap: Option<f64>,
    /// Remove one limit, keeping the others: gait-period, dead-zone-width or
    /// assistance-cap (may be repeated).
    #[arg(long, value_name = "LIMIT")]
    unset: Vec<String>,
    /// Remove every limit (a new record without limits).
    #[arg(long)]
    clear: bool,
    /// Who sets them (free text: a role or initials), required to set.
    #[arg(long, value_name = "TEXT")]
    by: Option<String>,
    #[command(flatten)]
    db: DbArgs,
}

/// `cdpr-aan patients ...`.
pub fn patients(action: PatientsAction) -> Result<()> {
    match action {
        PatientsAction::Add {
            id,
            allow_id,
            note,
            db,
        } => {
            if allow_id {
                cdpr_store::check_patient_id(&id)?;
            } else {
                cdpr_store::check_id_is_code(&id)?;
            }
            let mut store = db.open()?;
            store.add_patient(&id, &note)?;
            println!("patient {id} added to {}", store.path().display());
        }
        PatientsAction::List { db } => {
            let store = db.open_existing()?;
            let list = store.patients()?;
            if list.is_empty() {
                println!("no patients in {}", store.path().display());
                return Ok(());
            }
            println!("{:<32} {:>8} {:<10}  note", "patient", "sessions", "last");
            for p in list {
                println!(
                    "{:<32} {:>8} {:<10}  {}",
                    p.id,
                    p.sessions,
                    p.last_date.as_deref().unwrap_or("-"),
                    p.note
                );
            }
        }
        PatientsAction::Show { id, db } => show(&db.open_existing()?, &id)?,
        PatientsAction::Limits(a) => limits(a)?,
        PatientsAction::Export { id, out, db } => {
            cdpr_store::check_patient_id(&id)?;
            crate::output::check_target(&out)?;
            let store = db.open_existing()?;
            store.patient(&id)?;
            super::export::export(&store, &id, &out)?;
            println!("sessions of {id} in {}", out.display());
        }
        PatientsAction::Delete { id, yes, db } => {
            cdpr_store::check_patient_id(&id)?;
            let mut store = db.open_existing()?;
            let p = store.patient(&id);
            // a patient deleted beside a reader: their rows are gone, their bytes may not be
            let p = match p {
                Err(cdpr_store::StoreError::NoPatient(_)) if yes => {
                    return finish_delete(&mut store, &id);
                }
                p => p?,
            };
            if !yes {
                bail!(
                    "this deletes patient {id} and their {} sessions from {} for good: add --yes to confirm",
                    p.sessions,
                    store.path().display()
                );
            }
            return finish_delete(&mut store, &id);
        }
    }
    Ok(())
}

/// Deletes the patient's rows and says whether their space was reclaimed; when another
/// program kept it from being, an error says so and how to finish.
fn finish_delete(store: &mut Store, id: &str) -> Result<()> {
    let d = store.delete_patient(id)?;
    let rows = format!(
        "{} sessions, {} cycles, {} limits records",
        d.sessions, d.cycles, d.limits
    );
    if !d.reclaimed {
        println!("patient {id} deleted: {rows}");
        bail!(
            "the space of patient {id} is not reclaimed: another program has {} open (its reads keep the old pages), so their ID is still in the file; close it and run `cdpr-aan patients delete {id} --yes` again",
            store.path().display()
        );
    }
    println!(
        "patient {id} deleted: {rows}; space reclaimed, the ID is in neither the file nor its log (run folders on disk are left alone)"
    );
    Ok(())
}

/// A limit by its `--unset` name.
fn parse_limit_name(name: &str) -> Result<LimitName> {
    LimitName::from_name(name).ok_or_else(|| {
        anyhow::anyhow!(
            "--unset `{name}` is not a limit: expected gait-period, dead-zone-width or assistance-cap"
        )
    })
}

fn show(store: &Store, id: &str) -> Result<()> {
    let p = store.patient(id)?;
    println!("patient {} (added {}){}", p.id, p.created_at, note(&p.note));
    match store.limits(id)? {
        Some(l) if !l.limits.is_empty() => {
            println!(
                "limits: {} (set by {} at {})",
                describe(&l.limits),
                l.set_by,
                l.set_at
            )
        }
        _ => println!("limits: none"),
    }
    let sessions = store.sessions(id)?;
    println!("{} sessions", sessions.len());
    if !sessions.is_empty() {
        println!(
            "{:>7} {:<10} {:<8} {:<4} {:>6} {:>11} {:>10} {:>5}  folder",
            "session", "date", "source", "law", "cycles", "assist N s", "rms e m", "trips"
        );
    }
    for s in &sessions {
        let cycles = store.cycles(s.id)?;
        let row = crate::commands::progress::ProgressRow::of(s, &cycles);
        println!(
            "{:>7} {:<10} {:<8} {:<4} {:>6} {:>11.3} {:>10.5} {:>5}  {}{}",
            s.number,
            s.data.date,
            s.data.source,
            s.data.law,
            s.cycle_count,
            row.assistance_n_s,
            row.rms_position_error_m,
            s.data.trips,
            s.data.folder.as_deref().unwrap_or("-"),
            match (s.data.complete, s.data.trips) {
                (true, 0) => "",
                (true, _) => "  (tripped)",
                _ => "  (incomplete)",
            }
        );
    }
    if let Some(last) = store.resume_from(id, Date::today().plus_days(1))? {
        println!(
            "last completed, untripped session {} ({}): |W| = {} at its end, {} law, {} cables",
            last.number,
            last.data.date,
            Short(last.data.weights_norm),
            last.data.law,
            last.data.cables
        );
    }
    Ok(())
}

fn note(n: &str) -> String {
    if n.is_empty() {
        String::new()
    } else {
        format!(": {n}")
    }
}
fn limits(a: LimitsArgs) -> Result<()> {
    let new = Limits {
        gait_period_s: a.gait_period,
        dead_zone_width_m: a.dead_zone_width,
        assistance_cap_n: a.assistance_cap,
    };
    cdpr_store::check_patient_id(&a.id)?;
    check_ranges(&new, true)?;
    let named = a
        .unset
        .iter()
        .map(|n| parse_limit_name(n))
        .collect::<Result<Vec<_>>>()?;
    if a.clear && !(new.is_empty() && named.is_empty()) {
        bail!(
            "--clear removes every limit: give it alone, without --unset, --gait-period, --dead-zone-width or --assistance-cap"
        );
    }
    for name in &named {
        if new.get(*name).is_some() {
            bail!(
                "--unset {0} and --{0} together: give one (set it, or remove it)",
                name.name()
            );
        }
    }
    let unset: Vec<LimitName> = if a.clear {
        LimitName::ALL.to_vec()
    } else {
        named
    };
    if new.is_empty() && unset.is_empty() {
        let store = a.db.open_existing()?;
        let history = store.limits_history(&a.id)?;
        if history.is_empty() {
            println!("patient {}: no limits set", a.id);
        }
        for l in history {
            println!("{}  by {}: {}", l.set_at, l.set_by, describe(&l.limits));
        }
        return Ok(());
    }
    let Some(by) = a.by.as_deref() else {
        bail!("--by is missing: say who sets the limits (a role or initials), e.g. --by 'PT AB'");
    };
    let mut store = a.db.open_existing()?;
    let now = store.set_limits(&a.id, &new, &unset, by)?;
    println!("patient {}: limits now {} (by {by})", a.id, describe(&now));
    Ok(())
}
