//! `cdpr-aan clinic`: a patient's course on a screen, read only and local. The view's
//! server (its connection limits, `Host` and `Origin` checks, GET only) serves a page of
//! the store's patients and, per patient, their sessions (date, law, limits in force,
//! assistance, error, trips, the command that replays the session in `cdpr-aan view`) and
//! progress figures, from `/patients.json` and `/patient/ID.json`. The store is opened
//! read only for every request: writes stay in the CLI, where they are logged.

use super::server;
use crate::commands::db::DbArgs;
use crate::commands::progress::ProgressRow;
use anyhow::Result;
use cdpr_store::{Date, Store};
use clap::Args;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The page.
const PAGE: &str = include_str!("../../web/clinic.html");

/// Arguments of `clinic`.
#[derive(Args)]
pub struct ClinicArgs {
    /// Port on 127.0.0.1 (0: any free one).
    #[arg(long, default_value_t = 8130)]
    port: u16,
    #[command(flatten)]
    db: DbArgs,
}

/// `/patients.json`: every patient with their number of sessions and last date.
pub fn patients_json(path: &Path) -> Result<serde_json::Value> {
    let store = Store::open_read_only(path)?;
    let list: Vec<_> = store
        .patients()?
        .into_iter()
        .map(|p| {
            json!({"id": p.id, "note": p.note, "sessions": p.sessions, "last_date": p.last_date})
        })
        .collect();
    Ok(json!({ "patients": list }))
}

/// `/patient/ID.json`: the patient, their limits and every session with its progress row.
pub fn patient_json(path: &Path, id: &str) -> Result<Option<serde_json::Value>> {
    if cdpr_store::check_patient_id(id).is_err() {
        return Ok(None);
    }
    let store = Store::open_read_only(path)?;
    let p = match store.patient(id) {
        Ok(p) => p,
        Err(cdpr_store::StoreError::NoPatient(_)) => return Ok(None),
        Err(e) => return Err(e.into()),
    };
    let limits = store.limits(id)?.map(|l| l.limits).unwrap_or_default();
    let sessions = store.sessions(id)?;
    let first = sessions
        .iter()
        .filter_map(|s| Date::parse(&s.data.date).ok())
        .min();
    let mut out = Vec::new();
    for s in &sessions {
        let row = ProgressRow::of(s, &store.cycles(s.id)?);
        let in_force = s
            .data
            .limits_json
            .as_deref()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok())
            .map(|v| v["in_force"].clone())
            .unwrap_or(serde_json::Value::Null);
        out.push(json!({
            "number": s.number,
            "date": s.data.date,
            "day": first.map(|f| row.day(f)),
            "source": s.data.source,
            "law": s.data.law,
            "scenario": s.data.scenario_name,
            "complete": s.data.complete,
            "cycles": s.cycle_count,
            "limits_in_force": in_force,
            "limits_text": limits_text(&in_force),
            "assistance_n_s": finite(row.assistance_n_s),
            "rms_position_error_m": finite(row.rms_position_error_m),
            "dead_zone_fraction": row.dead_zone_fraction,
            "cycles_to_converge": row.cycles_to_converge,
            "trips": s.data.trips,
            "trip": s.data.trip,
            "folder": s.data.folder,
        }));
    }
    Ok(Some(json!({
        "patient": {"id": p.id, "note": p.note, "created_at": p.created_at},
        "limits_text": crate::commands::session::describe(&limits),
        "sessions": out,
    })))
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The limits in force of a session's record in words: `assistance cap 5 N (scenario)`.
fn limits_text(in_force: &serde_json::Value) -> String {
    let Some(map) = in_force.as_object().filter(|m| !m.is_empty()) else {
        return "none".into();
    };
    map.iter()
        .map(|(k, v)| {
            format!(
                "{} {} ({})",
                k.replace('_', " "),
                v["value"],
                v["from"].as_str().unwrap_or("?")
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// `cdpr-aan clinic --db PATH [--port N]`.
pub fn clinic(args: ClinicArgs) -> Result<()> {
    let path: PathBuf = args.db.path()?;
    // the store is checked before serving: a bad --db is one sentence, not a page of errors
    drop(Store::open_read_only(&path)?);
    let db = Arc::new(path.clone());
    let routes: server::Routes = Arc::new(move |route: &str| {
        let body = |v: serde_json::Value| bytes::Bytes::from(v.to_string());
        if route == "/patients.json" {
            return Some(patients_json(&db).map(body));
        }
        let id = route.strip_prefix("/patient/")?.strip_suffix(".json")?;
        match patient_json(&db, id) {
            Ok(Some(v)) => Some(Ok(body(v))),
            Ok(None) => None,
            Err(e) => Some(Err(e)),
        }
    });
    let server = server::Server::bind(
        "127.0.0.1",
        args.port,
        Arc::new(PAGE.to_string()),
        routes,
        None,
    )?;
    println!(
        "clinic of {} at http://{}/ (read only; Ctrl-C to stop)",
        path.display(),
        server.addr()
    );
    while !crate::output::interrupted() && server.running() {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    server.stop();
    Ok(())
}
