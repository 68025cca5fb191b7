//! What the store holds, as Rust values: patients, limits, sessions, cycles, and the
//! checks of what a user may name them.

use crate::{MAX_TEXT, StoreError};

/// A patient: a pseudonymous code, a note, when added, and their sessions so far.
#[derive(Clone, Debug, PartialEq)]
pub struct Patient {
    /// The pseudonymous ID.
    pub id: String,
    /// Free text (no names: see docs/sessions.md).
    pub note: String,
    /// When added (RFC 3339, UTC).
    pub created_at: String,
    /// Sessions recorded.
    pub sessions: u32,
    /// Date of the last session.
    pub last_date: Option<String>,
}

/// A therapist's limits for a patient. `None` leaves the scenario's value.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Limits {
    /// Gait-cycle period (s): `trajectory.period`.
    pub gait_period_s: Option<f64>,
    /// Width of the dead zone (m): the error the controller leaves alone.
    pub dead_zone_width_m: Option<f64>,
    /// Cap on the assistance wrench beyond weight support (N, norm of the wrench).
    pub assistance_cap_n: Option<f64>,
}

impl Limits {
    /// Whether no limit is set.
    pub fn is_empty(&self) -> bool {
        self == &Self::default()
    }

    /// The value of one limit.
    pub fn get(&self, name: LimitName) -> Option<f64> {
        match name {
            LimitName::GaitPeriod => self.gait_period_s,
            LimitName::DeadZoneWidth => self.dead_zone_width_m,
            LimitName::AssistanceCap => self.assistance_cap_n,
        }
    }

    /// The limit's slot.
    pub fn slot(&mut self, name: LimitName) -> &mut Option<f64> {
        match name {
            LimitName::GaitPeriod => &mut self.gait_period_s,
            LimitName::DeadZoneWidth => &mut self.dead_zone_width_m,
            LimitName::AssistanceCap => &mut self.assistance_cap_n,
        }
    }

    /// `self` with every limit `update` sets replaced and every one in `unset` removed; the
    /// others kept.
    pub fn merged(&self, update: &Limits, unset: &[LimitName]) -> Limits {
        let mut out = self.clone();
        for name in LimitName::ALL {
            if let Some(v) = update.get(name) {
                *out.slot(name) = Some(v);
            }
            if unset.contains(&name) {
                *out.slot(name) = None;
            }
        }
        out
    }
}

/// One of the therapist's limits, as `--unset` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitName {
    /// `gait-period`.
    GaitPeriod,
    /// `dead-zone-width`.
    DeadZoneWidth,
    /// `assistance-cap`.
    AssistanceCap,
}

impl LimitName {
    /// Every limit.
    pub const ALL: [LimitName; 3] = [
        LimitName::GaitPeriod,
        LimitName::DeadZoneWidth,
        LimitName::AssistanceCap,
    ];

    /// Its name on the command line (`--unset NAME`, the flag `--NAME`).
    pub fn name(self) -> &'static str {
        match self {
            LimitName::GaitPeriod => "gait-period",
            LimitName::DeadZoneWidth => "dead-zone-width",
            LimitName::AssistanceCap => "assistance-cap",
        }
    }

    /// The limit of a name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.name() == name)
    }
}

/// Limits as stored: who set them and when.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitsRecord {
    /// The limits.
    pub limits: Limits,
    /// Who set them (free text: a role or initials).
    pub set_by: String,
    /// When (RFC 3339, UTC).
    pub set_at: String,
}

/// One gait cycle of a session.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CycleRecord {
    /// Cycle number, 1-based.
    pub cycle: u32,
    /// Control samples.
    pub samples: u32,
    /// Length (s).
    pub duration_s: f64,
    /// `sum |tau0| dt` (N s).
    pub effort_n_s: f64,
    /// The part of the effort that holds the body's weight (N s).
    pub weight_support_n_s: f64,
    /// The assistance beyond weight support (N s).
    pub assistance_n_s: f64,
    /// The network's part, `sum |f_hat| dt` (N s).
    pub nn_effort_n_s: f64,
    /// RMS position error (m).
    pub rms_position_error_m: f64,
    /// Largest position error (m).
    pub max_position_error_m: f64,
    /// Time with the position error inside the dead-zone tunnel (s), when measured.
    pub dead_zone_s: Option<f64>,
    /// Every metric of the cycle, as JSON.
    pub metrics_json: String,
}

/// A session to record.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NewSession {
    /// The patient.
    pub patient: String,
    /// The session's date (YYYY-MM-DD).
    pub date: String,
    /// When it was recorded (RFC 3339, UTC).
    pub recorded_at: String,
    /// What made it: `simulate` or `serve`.
    pub source: String,
    /// Scenario name.
    pub scenario_name: String,
    /// The scenario as it ran (TOML).
    pub scenario_toml: String,
    /// The robot (TOML).
    pub robot_toml: String,
    /// Control law (`aan`, `pd`).
    pub law: String,
    /// Cables.
    pub cables: u32,
    /// Neurons of the network.
    pub neurons: u32,
    /// Whether every cycle ran.
    pub complete: bool,
    /// Supervisor trips (0 or 1 today: a trip holds the body to the end).
    pub trips: u32,
    /// The trip in words.
    pub trip: Option<String>,
    /// Cycles to converge into the dead-zone tunnel.
    pub cycles_to_converge: Option<u32>,
    /// `W` at the end (weights.csv text).
    pub final_weights: String,
    /// `|W|_F` at the end.
    pub weights_norm: f64,
    /// The run folder.
    pub folder: Option<String>,
    /// The run's summary.json.
    pub summary_json: String,
    /// The therapist limits the session ran under (JSON), if any.
    pub limits_json: Option<String>,
    /// Its cycles.
    pub cycles: Vec<CycleRecord>,
}

/// A recorded session (its cycles are read with [`Store::cycles`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Session {
    /// Row ID.
    pub id: i64,
    /// Its number among the patient's sessions (1 for their first recorded, then in order
    /// of recording).
    pub number: u32,
    /// Everything recorded (with `cycles` empty).
    pub data: NewSession,
    /// Cycles recorded.
    pub cycle_count: u32,
}

/// Rows removed by [`Store::delete_patient`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Deleted {
    /// Sessions.
    pub sessions: u64,
    /// Cycles.
    pub cycles: u64,
    /// Limits records.
    pub limits: u64,
    /// Whether the space was reclaimed: the write-ahead log emptied into the file, the file
    /// rebuilt (`VACUUM`), and the ID found in neither. `false` when another connection
    /// kept the log from being emptied: the rows are gone, but their bytes may remain.
    pub reclaimed: bool,
}

pub(crate) fn check_text(what: &str, text: &str) -> Result<(), StoreError> {
    if text.len() > MAX_TEXT {
        return Err(StoreError::Invalid(format!(
            "{what} is {} bytes long: at most {MAX_TEXT}",
            text.len()
        )));
    }
    if text
        .chars()
        .any(|c| c.is_control() && c != '\n' && c != '\t')
    {
        return Err(StoreError::Invalid(format!(
            "{what} holds a control character"
        )));
    }
    Ok(())
}
