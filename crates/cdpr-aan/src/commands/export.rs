//! `patients export`: every session of a patient as CSV and JSON, private to the user
//! (the files 0600 in a folder 0700, as the store itself).

use crate::output::OutputFolder;
use anyhow::{Context, Result};
use cdpr_store::{Date, Store};
use serde_json::json;
use std::path::Path;

/// `patients export`: `sessions.csv` (one row a session, the progress columns),
/// `cycles.csv` (one row a cycle) and `sessions.json` (every session whole: scenario, robot,
/// summary, weights, limits), through a staged folder.
pub fn export(store: &Store, id: &str, out: &Path) -> Result<()> {
    let sessions = store.sessions(id)?;
    let folder = OutputFolder::begin(out)?;
    let dir = folder.path();
    let mut csv = String::from(crate::commands::progress::CSV_HEADER);
    csv.push('\n');
    let mut cycles_csv = String::from(
        "session,date,cycle,samples,duration_s,effort_n_s,weight_support_n_s,assistance_n_s,nn_effort_n_s,rms_position_error_m,max_position_error_m,dead_zone_s\n",
    );
    let mut all = Vec::new();
    let first = sessions
        .iter()
        .filter_map(|s| Date::parse(&s.data.date).ok())
        .min()
        .unwrap_or_else(Date::today);
    for s in &sessions {
        let cycles = store.cycles(s.id)?;
        csv.push_str(&crate::commands::progress::ProgressRow::of(s, &cycles).csv_line_from(first));
        csv.push('\n');
        for c in &cycles {
            cycles_csv.push_str(&format!(
                "{},{},{},{},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{}\n",
                s.id,
                s.data.date,
                c.cycle,
                c.samples,
                c.duration_s,
                c.effort_n_s,
                c.weight_support_n_s,
                c.assistance_n_s,
                c.nn_effort_n_s,
                c.rms_position_error_m,
                c.max_position_error_m,
                c.dead_zone_s.map(|v| format!("{v:?}")).unwrap_or_default()
            ));
        }
        let d = &s.data;
        let parse = |t: &str| {
            serde_json::from_str::<serde_json::Value>(t).unwrap_or(serde_json::Value::Null)
        };
        all.push(json!({
            "id": s.id,
            "date": d.date,
            "recorded_at": d.recorded_at,
            "source": d.source,
            "scenario_name": d.scenario_name,
            "law": d.law,
            "cables": d.cables,
            "neurons": d.neurons,
            "complete": d.complete,
            "trips": d.trips,
            "trip": d.trip,
            "cycles_to_converge": d.cycles_to_converge,
            "weights_norm": d.weights_norm,
            "final_weights_csv": d.final_weights,
            "folder": d.folder,
            "limits": d.limits_json.as_deref().map(parse),
            "summary": parse(&d.summary_json),
            "scenario_toml": d.scenario_toml,
            "robot_toml": d.robot_toml,
            "cycles": cycles.iter().map(|c| parse(&c.metrics_json)).collect::<Vec<_>>(),
        }));
    }
    let limits: Vec<_> = store
        .limits_history(id)?
        .into_iter()
        .map(|l| {
            json!({
                "set_at": l.set_at, "set_by": l.set_by,
                "gait_period_s": l.limits.gait_period_s,
                "dead_zone_width_m": l.limits.dead_zone_width_m,
                "assistance_cap_n": l.limits.assistance_cap_n,
            })
        })
        .collect();
    let p = store.patient(id)?;
    let doc = json!({
        "patient": {"id": p.id, "note": p.note, "created_at": p.created_at},
        "schema_version": store.schema_version()?,
        "limits": limits,
        "sessions": all,
    });
    write_private(&dir.join("sessions.csv"), csv.as_bytes())?;
    write_private(&dir.join("cycles.csv"), cycles_csv.as_bytes())?;
    write_private(
        &dir.join("sessions.json"),
        serde_json::to_string_pretty(&doc)?.as_bytes(),
    )?;
    set_mode(dir, 0o700)?;
    folder.publish_unless_interrupted()
}

/// Writes `contents` to `path` with mode 0600 (only the owner reads it), through a
/// temporary name in the same folder.
fn write_private(path: &Path, contents: &[u8]) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let name = path
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&tmp)
        .and_then(|mut f| f.write_all(contents).and_then(|()| f.sync_all()));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("cannot write {}", tmp.display()));
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
}

fn set_mode(path: &Path, mode: u32) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
        .with_context(|| format!("cannot make {} private", path.display()))
}
