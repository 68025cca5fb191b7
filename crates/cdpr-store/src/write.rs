//! Writing the store, each write one transaction: a patient, a deletion (and the space
//! reclaimed), limits, a session with its cycles.

use crate::open::{file_contains, sql_error};
use crate::records::check_text;
use crate::{
    Date, Deleted, LimitName, Limits, NewSession, Store, StoreError, check_patient_id,
    utc_now_rfc3339,
};
use rusqlite::{OptionalExtension, TransactionBehavior, params};

/// How long reclaiming waits for a reader to let go of the write-ahead log.
const RECLAIM_WAIT: std::time::Duration = std::time::Duration::from_millis(500);

impl Store {
    /// Adds a patient.
    pub fn add_patient(&mut self, id: &str, note: &str) -> Result<(), StoreError> {
        check_patient_id(id)?;
        check_text("the note", note)?;
        let now = utc_now_rfc3339();
        let path = self.path.clone();
        let sql = |e| sql_error(&path, e);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let exists: bool = tx
            .query_row("SELECT 1 FROM patients WHERE id = ?1", [id], |_| Ok(()))
            .optional()
            .map_err(sql)?
            .is_some();
        if exists {
            return Err(StoreError::PatientExists(id.into()));
        }
        tx.execute(
            "INSERT INTO patients (id, note, created_at) VALUES (?1, ?2, ?3)",
            params![id, note, now],
        )
        .map_err(sql)?;
        tx.commit().map_err(sql)
    }

    /// Deletes the patient and every row of theirs (sessions, cycles, limits), then
    /// reclaims the space ([`Store::reclaim`]). A patient already deleted whose ID is still
    /// in the file (another connection kept the space from being reclaimed) is reclaimed
    /// again, with no rows to delete.
    pub fn delete_patient(&mut self, id: &str) -> Result<Deleted, StoreError> {
        check_patient_id(id)?;
        let path = self.path.clone();
        let sql = |e| sql_error(&path, e);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let exists = tx
            .query_row("SELECT 1 FROM patients WHERE id = ?1", [id], |_| Ok(()))
            .optional()
            .map_err(sql)?
            .is_some();
        if !exists {
            drop(tx);
            if self.id_in_file(id) {
                let reclaimed = self.reclaim(id)?;
                return Ok(Deleted {
                    reclaimed,
                    ..Deleted::default()
                });
            }
            return Err(StoreError::NoPatient(id.into()));
        }
        let cycles = tx
            .execute(
                "DELETE FROM cycles WHERE session IN (SELECT id FROM sessions WHERE patient = ?1)",
                [id],
            )
            .map_err(sql)? as u64;
        let sessions = tx
            .execute("DELETE FROM sessions WHERE patient = ?1", [id])
            .map_err(sql)? as u64;
        let limits = tx
            .execute("DELETE FROM limits WHERE patient = ?1", [id])
            .map_err(sql)? as u64;
        tx.execute("DELETE FROM patients WHERE id = ?1", [id])
            .map_err(sql)?;
        tx.commit().map_err(sql)?;
        let reclaimed = self.reclaim(id)?;
        Ok(Deleted {
            sessions,
            cycles,
            limits,
            reclaimed,
        })
    }

    /// Reclaims the space of deleted rows and says whether it was: rebuilds the file
    /// (`VACUUM`), empties the write-ahead log into it (`wal_checkpoint(TRUNCATE)`), then
    /// searches the file and its log for `id`. `false` when another connection reads the
    /// store (the log cannot be emptied while it does, and the old pages stay), or when the
    /// text of `id` still occurs in either file.
    pub fn reclaim(&mut self, id: &str) -> Result<bool, StoreError> {
        let path = self.path.clone();
        match self.conn.execute_batch("VACUUM") {
            Ok(()) => {}
            Err(e) if e.sqlite_error_code() == Some(rusqlite::ErrorCode::DatabaseBusy) => {
                return Ok(false);
            }
            Err(e) => return Err(sql_error(&path, e)),
        }
        // a reader holds the log: wait a little, not the full lock timeout
        let _ = self.conn.busy_timeout(RECLAIM_WAIT);
        let checkpoint = self
            .conn
            .query_row("PRAGMA wal_checkpoint(TRUNCATE)", [], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, i64>(2)?,
                ))
            });
        let _ = self.conn.busy_timeout(crate::BUSY_TIMEOUT);
        let (busy, log, done) = match checkpoint {
            Ok(c) => c,
            Err(e) if e.sqlite_error_code() == Some(rusqlite::ErrorCode::DatabaseBusy) => {
                return Ok(false);
            }
            Err(e) => return Err(sql_error(&path, e)),
        };
        Ok(busy == 0 && log == done && !self.id_in_file(id))
    }

    /// Whether the text of `id` occurs in the file or its write-ahead log.
    fn id_in_file(&self, id: &str) -> bool {
        let wal = crate::open::wal_path(&self.path);
        file_contains(&self.path, id.as_bytes()) || file_contains(&wal, id.as_bytes())
    }

    /// Changes the patient's limits: those `update` sets take its values, those in `unset`
    /// are removed, every other one is kept as it was. The result is a new record (the
    /// history is kept), read and written in one transaction, and returned. `set_by` is free
    /// text saying who (a role or initials).
    pub fn set_limits(
        &mut self,
        id: &str,
        update: &Limits,
        unset: &[LimitName],
        set_by: &str,
    ) -> Result<Limits, StoreError> {
        check_patient_id(id)?;
        check_text("--by", set_by)?;
        if set_by.trim().is_empty() {
            return Err(StoreError::Invalid(
                "--by is empty: say who sets the limits (a role or initials)".into(),
            ));
        }
        for (name, v) in [
            ("gait period", update.gait_period_s),
            ("dead-zone width", update.dead_zone_width_m),
            ("assistance cap", update.assistance_cap_n),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(StoreError::Invalid(format!(
                    "the {name} limit {v} is invalid: expected a positive number"
                )));
            }
        }
        let now = utc_now_rfc3339();
        let path = self.path.clone();
        let sql = |e| sql_error(&path, e);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let exists = tx
            .query_row("SELECT 1 FROM patients WHERE id = ?1", [id], |_| Ok(()))
            .optional()
            .map_err(sql)?
            .is_some();
        if !exists {
            return Err(StoreError::NoPatient(id.into()));
        }
        let current = tx
            .query_row(
                "SELECT gait_period_s, dead_zone_width_m, assistance_cap_n
                 FROM limits WHERE patient = ?1 ORDER BY id DESC LIMIT 1",
                [id],
                |r| {
                    Ok(Limits {
                        gait_period_s: r.get(0)?,
                        dead_zone_width_m: r.get(1)?,
                        assistance_cap_n: r.get(2)?,
                    })
                },
            )
            .optional()
            .map_err(sql)?
            .unwrap_or_default();
        let limits = current.merged(update, unset);
        tx.execute(
            "INSERT INTO limits (patient, set_at, set_by, gait_period_s, dead_zone_width_m, assistance_cap_n)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![
                id,
                now,
                set_by,
                limits.gait_period_s,
                limits.dead_zone_width_m,
                limits.assistance_cap_n
            ],
        )
        .map_err(sql)?;
        tx.commit().map_err(sql)?;
        Ok(limits)
    }

    /// Records a session and its cycles in one transaction: a kill leaves either no trace
    /// of it or all of it. Its date must pass [`Date::check_not_before_2000`]. Returns its row ID
    /// and its number among the patient's sessions.
    pub fn record_session(&mut self, s: &NewSession) -> Result<(i64, u32), StoreError> {
        check_patient_id(&s.patient)?;
        Date::parse(&s.date)?.check_not_before_2000()?;
        let path = self.path.clone();
        let sql = |e| sql_error(&path, e);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql)?;
        let exists = tx
            .query_row("SELECT 1 FROM patients WHERE id = ?1", [&s.patient], |_| {
                Ok(())
            })
            .optional()
            .map_err(sql)?
            .is_some();
        if !exists {
            return Err(StoreError::NoPatient(s.patient.clone()));
        }
        let number: i64 = tx
            .query_row(
                "SELECT COALESCE(MAX(number), 0) + 1 FROM sessions WHERE patient = ?1",
                [&s.patient],
                |r| r.get(0),
            )
            .map_err(sql)?;
        tx.execute(
            "INSERT INTO sessions (patient, date, recorded_at, source, scenario_name,
                 scenario_toml, robot_toml, law, cables, neurons, complete, trips, trip,
                 cycles_to_converge, final_weights, weights_norm, folder, summary_json, limits_json,
                 number)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20)",
            params![
                s.patient,
                s.date,
                s.recorded_at,
                s.source,
                s.scenario_name,
                s.scenario_toml,
                s.robot_toml,
                s.law,
                s.cables,
                s.neurons,
                s.complete,
                s.trips,
                s.trip,
                s.cycles_to_converge,
                s.final_weights,
                s.weights_norm,
                s.folder,
                s.summary_json,
                s.limits_json,
                number
            ],
        )
        .map_err(sql)?;
        let id = tx.last_insert_rowid();
        {
            let mut stmt = tx
                .prepare(
                    "INSERT INTO cycles (session, cycle, samples, duration_s, effort_n_s,
                         weight_support_n_s, assistance_n_s, nn_effort_n_s,
                         rms_position_error_m, max_position_error_m, metrics_json, dead_zone_s)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
                )
                .map_err(sql)?;
            for c in &s.cycles {
                stmt.execute(params![
                    id,
                    c.cycle,
                    c.samples,
                    c.duration_s,
                    c.effort_n_s,
                    c.weight_support_n_s,
                    c.assistance_n_s,
                    c.nn_effort_n_s,
                    c.rms_position_error_m,
                    c.max_position_error_m,
                    c.metrics_json,
                    c.dead_zone_s
                ])
                .map_err(sql)?;
            }
        }
        tx.commit().map_err(sql)?;
        Ok((id, number as u32))
    }
}

#[cfg(test)]
mod tests {
    use crate::Store;

    /// A full disk is its own sentence (SQLite's `SQLITE_FULL`, here from a page limit),
    /// and the write is rolled back.
    #[test]
    fn a_full_disk_is_said_so() {
        let dir = std::env::temp_dir().join(format!("cdpr-store-full-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut store = Store::open(&dir.join("s.sqlite")).unwrap_or_else(|e| panic!("{e}"));
        let pages: i64 = store
            .conn
            .query_row("PRAGMA page_count", [], |r| r.get(0))
            .unwrap_or(0);
        let _ = store
            .conn
            .execute_batch(&format!("PRAGMA max_page_count = {}", pages + 1));
        let note = "n".repeat(1900);
        let err = (0..100)
            .map(|k| store.add_patient(&format!("P{k}"), &note))
            .find_map(Result::err)
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("is full: nothing was written"),
            "not a full-disk sentence: {err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
