//! What a run reports: facts before it starts, every sample to an [`Observer`], the
//! options it takes and the summary it ends with.

#[allow(clippy::wildcard_imports)]
use super::*;

/// Largest drift of the body after a trip (m) for a hold to count as holding it (`held` or
/// `degraded`); more is a fall, whatever the supervisor's state says.
pub const MAX_DRIFT_AFTER_TRIP_M: f64 = 0.05;

/// Facts about a run, given to the observer before the first sample.
#[derive(Clone, Debug)]
pub struct RunInfo {
    /// Scenario name.
    pub name: String,
    /// Number of cables.
    pub cables: usize,
    /// Control periods to run.
    pub total_steps: u64,
    /// Control period (s).
    pub dt: Real,
    /// Gait-cycle period (s).
    pub period: Real,
    /// Cycles to run.
    pub cycles: u32,
}

/// One control sample, for any number of cables.
#[derive(Clone, Copy, Debug)]
pub struct SampleView<'a> {
    /// Cycle (1-based).
    pub cycle: u32,
    /// Time (s).
    pub t: Real,
    /// Desired state.
    pub desired: &'a DesiredState,
    /// True body state.
    pub state: &'a PlantState,
    /// Controller output (stale when `controlled` is false).
    pub control: &'a ControlOutput,
    /// Whether the controller ran.
    pub controlled: bool,
    /// Tensions sent (N).
    pub tensions: &'a [Real],
    /// Tensions applied by the cables (N).
    pub applied: &'a [Real],
    /// Saturation at `tau_max`.
    pub saturated: bool,
    /// Subject wrench (N, N, N m).
    pub subject: &'a Wrench,
    /// Supervisor state.
    pub supervisor: SupervisorState,
    /// Fault tripped in this sample.
    pub tripped: Option<FaultReason>,
    /// Tension factor of the measured pose (`cdpr_core::closure`; <= 0 outside the
    /// wrench-closure workspace).
    pub closure_margin: Real,
}

/// Sees a run as it goes. Every method has a do-nothing default.
pub trait Observer {
    /// Before the first sample.
    fn begin(&mut self, _info: &RunInfo) -> Result<(), SimError> {
        Ok(())
    }
    /// After every control sample.
    fn sample(&mut self, _s: &SampleView<'_>) -> Result<(), SimError> {
        Ok(())
    }
    /// After every completed cycle.
    fn cycle_done(&mut self, _m: &CycleMetrics) {}
}

/// An observer that does nothing (summary-only runs).
impl Observer for () {}

/// Overrides for one run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Number of cycles instead of the scenario's.
    pub cycles: Option<u32>,
    /// Initial weights instead of the scenario's `initial_weights`.
    pub initial_weights: Option<Vec<Wrench>>,
}

/// What the supervisor did during a run.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SupervisorSummary {
    /// Enabled for this run.
    pub enabled: bool,
    /// State at the end; `None` (`"disabled"` in files) when the supervisor was off.
    #[serde(with = "state_or_disabled")]
    pub final_state: Option<SupervisorState>,
    /// Time of the trip (s), if it tripped.
    pub tripped_at_s: Option<Real>,
    /// Reason of the trip.
    pub reason: Option<FaultReason>,
    /// Samples in which the tension rate limit acted.
    pub rate_limited_samples: u64,
    /// Cables (1-based) left out of the allocation at the end (lost or declared failed).
    #[serde(default)]
    pub failed_cables: Vec<usize>,
    /// Largest distance (m) of the body's position from where it was at the trip, over the
    /// rest of the run; `None` without a trip. A hold that keeps this small held the body.
    #[serde(default)]
    pub drift_after_trip_m: Option<Real>,
    /// Whether every hold period after the trip found admissible tensions.
    #[serde(default = "yes")]
    pub hold_feasible: bool,
}

fn yes() -> bool {
    true
}

impl SupervisorSummary {
    /// Whether the run ended with the supervisor holding the body.
    pub fn holding(&self) -> bool {
        self.final_state == Some(SupervisorState::Holding)
    }

    /// The final state's name, `"disabled"` without a supervisor.
    pub fn state_name(&self) -> &'static str {
        self.final_state.map_or("disabled", SupervisorState::name)
    }

    /// What the trip did, in one phrase, or `None` without a trip: the state, time and
    /// reason, and whether the body stayed within
    /// [`MAX_DRIFT_AFTER_TRIP_M`](MAX_DRIFT_AFTER_TRIP_M) of where it was
    /// (a state is not a verdict: "holding" with the body falling is said so).
    pub fn trip_phrase(&self) -> Option<String> {
        let (t, reason) = (self.tripped_at_s?, self.reason?);
        let drift = self.drift_after_trip_m.unwrap_or(Real::INFINITY);
        let body = if drift <= MAX_DRIFT_AFTER_TRIP_M {
            format!("the body stayed within {} m", four_digits(drift))
        } else {
            format!(
                "the body moved {} m after the trip: not held",
                four_digits(drift)
            )
        };
        Some(format!(
            "supervisor {} from t = {t:.3} s ({reason}); {body}",
            self.state_name()
        ))
    }
}

/// `v` rounded to 4 significant digits, in its short form (`0.01708`, not `0.0170807`).
fn four_digits(v: Real) -> cdpr_core::math::Short {
    if v == 0.0 || !v.is_finite() {
        return cdpr_core::math::Short(v);
    }
    let scale = 10f64.powi(3 - v.abs().log10().floor() as i32);
    let r = (v * scale).round() / scale;
    cdpr_core::math::Short(if r.is_finite() { r } else { v })
}

/// `Option<SupervisorState>` in files: the state's name, or `"disabled"`. Use with
/// `#[serde(with = "cdpr_sim::run::state_or_disabled")]`.
pub mod state_or_disabled {
    use cdpr_core::supervisor::SupervisorState;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Writes the name.
    pub fn serialize<S: Serializer>(v: &Option<SupervisorState>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(state) => state.serialize(s),
            None => s.serialize_str("disabled"),
        }
    }

    /// Reads a name.
    pub fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<SupervisorState>, D::Error> {
        let name = String::deserialize(d)?;
        if name == "disabled" {
            return Ok(None);
        }
        SupervisorState::deserialize(serde::de::value::StrDeserializer::<D::Error>::new(&name))
            .map(Some)
    }
}

/// The result of a run: one [`CycleMetrics`] per completed cycle, and whether it completed.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Scenario description.
    pub description: String,
    /// Whether every cycle ran.
    pub complete: bool,
    /// Why the run stopped early, if it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Control law (`aan`, `pd` in files).
    pub law: ControlLaw,
    /// Subject kind.
    pub subject: String,
    /// Number of cables.
    pub cables: usize,
    /// Per-cycle metrics, in order (a partial last cycle is included when the run stopped).
    pub cycles: Vec<CycleMetrics>,
    /// The supervisor's record.
    pub supervisor: SupervisorSummary,
    /// Cycles to converge into the dead-zone tunnel and the asymptotic error.
    #[serde(default)]
    pub convergence: Convergence,
    /// Which cycles chattered, and the warning `simulate` prints.
    #[serde(default)]
    pub chatter: Chatter,
    /// `W` at the end (written to `weights.csv`, not to JSON).
    #[serde(skip)]
    pub final_weights: Vec<Wrench>,
    /// Controller state at the end (to resume).
    #[serde(skip)]
    pub final_state: ControllerState,
}

impl RunSummary {
    /// The last completed cycle.
    pub fn last_cycle(&self) -> Option<&CycleMetrics> {
        self.cycles.last()
    }
}
