//! Reading the store: patients, their limits, sessions and cycles.

use crate::{
    CycleRecord, Date, Limits, LimitsRecord, NewSession, Patient, Session, Store, StoreError,
    check_patient_id,
};

impl Store {
    /// Every patient, by ID.
    pub fn patients(&self) -> Result<Vec<Patient>, StoreError> {
        self.query_patients(None)
    }

    /// One patient.
    pub fn patient(&self, id: &str) -> Result<Patient, StoreError> {
        check_patient_id(id)?;
        self.query_patients(Some(id))?
            .pop()
            .ok_or_else(|| StoreError::NoPatient(id.into()))
    }

    fn query_patients(&self, id: Option<&str>) -> Result<Vec<Patient>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT p.id, p.note, p.created_at, COUNT(s.id), MAX(s.date)
                 FROM patients p LEFT JOIN sessions s ON s.patient = p.id
                 WHERE ?1 IS NULL OR p.id = ?1
                 GROUP BY p.id ORDER BY p.id",
            )
            .map_err(|e| self.sql(e))?;
        stmt.query_map([id], |r| {
            Ok(Patient {
                id: r.get(0)?,
                note: r.get(1)?,
                created_at: r.get(2)?,
                sessions: r.get(3)?,
                last_date: r.get(4)?,
            })
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| self.sql(e))
    }

    /// Every limits record of the patient, oldest first.
    pub fn limits_history(&self, id: &str) -> Result<Vec<LimitsRecord>, StoreError> {
        self.patient(id)?;
        let mut stmt = self
            .conn
            .prepare(
                "SELECT gait_period_s, dead_zone_width_m, assistance_cap_n, set_by, set_at
                 FROM limits WHERE patient = ?1 ORDER BY id",
            )
            .map_err(|e| self.sql(e))?;
        stmt.query_map([id], |r| {
            Ok(LimitsRecord {
                limits: Limits {
                    gait_period_s: r.get(0)?,
                    dead_zone_width_m: r.get(1)?,
                    assistance_cap_n: r.get(2)?,
                },
                set_by: r.get(3)?,
                set_at: r.get(4)?,
            })
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| self.sql(e))
    }

    /// The patient's limits in force (the last record), if any.
    pub fn limits(&self, id: &str) -> Result<Option<LimitsRecord>, StoreError> {
        Ok(self.limits_history(id)?.pop())
    }

    /// The patient's sessions, by date then order of recording.
    pub fn sessions(&self, id: &str) -> Result<Vec<Session>, StoreError> {
        self.patient(id)?;
        let mut stmt = self
            .conn
            .prepare(
                "SELECT s.id, patient, date, recorded_at, source, scenario_name, scenario_toml,
                        robot_toml, law, cables, neurons, complete, trips, trip,
                        cycles_to_converge, final_weights, weights_norm, folder, summary_json,
                        limits_json, (SELECT COUNT(*) FROM cycles c WHERE c.session = s.id),
                        COALESCE(number, 0)
                 FROM sessions s WHERE patient = ?1 ORDER BY date, s.id",
            )
            .map_err(|e| self.sql(e))?;
        stmt.query_map([id], |r| {
            Ok(Session {
                id: r.get(0)?,
                data: NewSession {
                    patient: r.get(1)?,
                    date: r.get(2)?,
                    recorded_at: r.get(3)?,
                    source: r.get(4)?,
                    scenario_name: r.get(5)?,
                    scenario_toml: r.get(6)?,
                    robot_toml: r.get(7)?,
                    law: r.get(8)?,
                    cables: r.get(9)?,
                    neurons: r.get(10)?,
                    complete: r.get(11)?,
                    trips: r.get(12)?,
                    trip: r.get(13)?,
                    cycles_to_converge: r.get(14)?,
                    final_weights: r.get(15)?,
                    weights_norm: r.get(16)?,
                    folder: r.get(17)?,
                    summary_json: r.get(18)?,
                    limits_json: r.get(19)?,
                    cycles: Vec::new(),
                },
                cycle_count: r.get(20)?,
                number: r.get(21)?,
            })
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| self.sql(e))
    }

    /// The session a new session of the patient dated `date` resumes from: their latest
    /// completed session without a supervisor trip dated on or before `date` (by date, then
    /// order of recording), if any. A tripped session held the body from its trip on, so its
    /// weights are not the network's answer to the patient.
    pub fn resume_from(&self, id: &str, date: Date) -> Result<Option<Session>, StoreError> {
        Ok(self.sessions(id)?.into_iter().rev().find(|s| {
            s.data.complete
                && s.data.trips == 0
                && Date::parse(&s.data.date).is_ok_and(|d| d <= date)
        }))
    }

    /// The cycles of session `session`, in order.
    pub fn cycles(&self, session: i64) -> Result<Vec<CycleRecord>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT cycle, samples, duration_s, effort_n_s, weight_support_n_s,
                        assistance_n_s, nn_effort_n_s, rms_position_error_m,
                        max_position_error_m, dead_zone_s, metrics_json
                 FROM cycles WHERE session = ?1 ORDER BY cycle",
            )
            .map_err(|e| self.sql(e))?;
        stmt.query_map([session], |r| {
            Ok(CycleRecord {
                cycle: r.get(0)?,
                samples: r.get(1)?,
                duration_s: r.get(2)?,
                effort_n_s: r.get(3)?,
                weight_support_n_s: r.get(4)?,
                assistance_n_s: r.get(5)?,
                nn_effort_n_s: r.get(6)?,
                rms_position_error_m: r.get(7)?,
                max_position_error_m: r.get(8)?,
                dead_zone_s: r.get(9)?,
                metrics_json: r.get(10)?,
            })
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| self.sql(e))
    }

    /// How many rows of each table mention the patient (0 everywhere after a delete).
    pub fn rows_of(&self, id: &str) -> Result<u64, StoreError> {
        self.conn
            .query_row(
                "SELECT (SELECT COUNT(*) FROM patients WHERE id = ?1)
                      + (SELECT COUNT(*) FROM sessions WHERE patient = ?1)
                      + (SELECT COUNT(*) FROM cycles WHERE session IN
                            (SELECT id FROM sessions WHERE patient = ?1))
                      + (SELECT COUNT(*) FROM limits WHERE patient = ?1)",
                [id],
                |r| r.get(0),
            )
            .map_err(|e| self.sql(e))
    }
}
