//! The supervisor: runs every control period between the controller and the motors, and
//! moves the robot to a safe hold on any single fault it detects.
//!
//! Checks, in order, each with a limit in [`SupervisorConfig`]:
//!
//! 1. a measurement arrived (watchdog: at most `watchdog_periods` missing in a row);
//! 2. it is finite and plausible: no pose jump larger than `max_speed dt + jump_allowance`;
//! 3. end-effector speed within `max_speed` and `max_angular_speed`;
//! 4. measured cable tensions (load cells or motor current, when available) above
//!    `slack_tension` (a snapped or slack cable) and below `tau_max + tension_tolerance`,
//!    and within `tension_tolerance` of what was commanded one period before (a weak motor);
//! 5. the pose inside the wrench-closure workspace with margin `min_closure_margin`
//!    (smallest null-vector entry over the largest);
//! 6. position tracking error below `max_position_error`;
//! 7. the controller and tension distribution succeeded and the tensions are inside the
//!    limits; then the tension rate is limited to `max_tension_rate` (reported, not a fault).
//!
//! States: [`SupervisorState::Ready`] (before [`Supervisor::start`]),
//! [`SupervisorState::Running`], and [`SupervisorState::Holding`], latched until
//! [`Supervisor::reset`]. Holding ramps the tensions linearly, within `hold_ramp_time`, from
//! those at the trip to a hold of the last valid pose: `tau0 = -G + K_hold (q - q_hold) +
//! D_hold q_dot` (gravity plus a stiff servo to the pose), distributed by the bounded method.
//! Every transition is recorded with its time and reason. Allocation-free.

use crate::controller::Measurement;
use crate::math::{Pose, Real, Tensions, Vector3, Wrench};
use crate::robot::{CableRobot, Kinematics};
use crate::tension::{TensionMethod, distribute, wrench_closure_margin};
use thiserror::Error;

/// Limits of the supervisor (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct SupervisorConfig {
    /// Largest translational speed of the body (m/s). Default 1.5.
    pub max_speed: Real,
    /// Largest angular speed (rad/s). Default 8.
    pub max_angular_speed: Real,
    /// Noise allowance on top of `max_speed dt` for a pose jump between samples (m, and
    /// rad for phi). Default 0.02.
    pub jump_allowance: Real,
    /// Smallest wrench-closure margin (null-vector min / max). Default 0.02.
    pub min_closure_margin: Real,
    /// Largest position tracking error `|e_p|` (m). Default 0.4.
    pub max_position_error: Real,
    /// Tolerance on measured tensions (N): widening of the limits and allowed difference from
    /// the previous command. Default 15.
    pub tension_tolerance: Real,
    /// A measured tension below this is a slack or snapped cable (N). Default 2.5 (half the
    /// paper's `tau_min`).
    pub slack_tension: Real,
    /// Largest tension rate `|d tau / dt|` (N/s); faster changes are rate-limited. Default
    /// 50000 (50 N per ms: above the 32 N/ms the paper scenarios need at their first step).
    pub max_tension_rate: Real,
    /// Missing measurements in a row before the watchdog trips. Default 5.
    pub watchdog_periods: u32,
    /// Time to ramp from the tensions at the trip to the hold (s). Default 0.05.
    pub hold_ramp_time: Real,
    /// Hold stiffness `K_hold` (N/m, N/m, N m/rad). Default (300, 300, 3).
    pub hold_stiffness: Vector3,
    /// Hold damping `D_hold` (N s/m, N s/m, N m s/rad). Default (60, 60, 0.6).
    pub hold_damping: Vector3,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            max_speed: 1.5,
            max_angular_speed: 8.0,
            jump_allowance: 0.02,
            min_closure_margin: 0.02,
            max_position_error: 0.4,
            tension_tolerance: 15.0,
            slack_tension: 2.5,
            max_tension_rate: 50_000.0,
            watchdog_periods: 5,
            hold_ramp_time: 0.05,
            hold_stiffness: Vector3::new(300.0, 300.0, 3.0),
            hold_damping: Vector3::new(60.0, 60.0, 0.6),
        }
    }
}

/// A supervisor limit with a bad value.
#[derive(Clone, Debug, Error, PartialEq)]
#[error("supervisor field `{field}` = {value} is invalid: expected a finite number > 0")]
pub struct SupervisorConfigError {
    /// Field name.
    pub field: &'static str,
    /// Offending value.
    pub value: Real,
}

impl SupervisorConfig {
    /// Checks that every limit is positive and finite.
    pub fn validate(&self) -> Result<(), SupervisorConfigError> {
        let fields = [
            ("max_speed", self.max_speed),
            ("max_angular_speed", self.max_angular_speed),
            ("jump_allowance", self.jump_allowance),
            ("min_closure_margin", self.min_closure_margin),
            ("max_position_error", self.max_position_error),
            ("tension_tolerance", self.tension_tolerance),
            ("slack_tension", self.slack_tension),
            ("max_tension_rate", self.max_tension_rate),
            ("hold_ramp_time", self.hold_ramp_time),
            ("watchdog_periods", self.watchdog_periods as Real),
        ];
        for (field, value) in fields {
            if !(value.is_finite() && value > 0.0) {
                return Err(SupervisorConfigError { field, value });
            }
        }
        for k in 0..3 {
            for (field, v) in [
                ("hold_stiffness", self.hold_stiffness[k]),
                ("hold_damping", self.hold_damping[k]),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(SupervisorConfigError { field, value: v });
                }
            }
        }
        Ok(())
    }
}

/// Where the supervisor is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SupervisorState {
    /// Not started: outputs the hold of the current pose.
    Ready,
    /// Passing the controller's tensions through its checks.
    Running,
    /// A fault tripped: ramping to and keeping the hold. Latched.
    Holding,
}

impl SupervisorState {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ready => "ready",
            Self::Running => "running",
            Self::Holding => "holding",
        }
    }
}

/// Why the supervisor left [`SupervisorState::Running`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FaultReason {
    /// `start` was called (not a fault: Ready to Running).
    Started,
    /// Too many measurements missing in a row.
    Watchdog,
    /// A NaN or infinite measurement.
    NonFiniteMeasurement,
    /// The pose jumped further than physically possible in one period.
    ImplausibleJump,
    /// Body speed above the limit.
    Overspeed,
    /// A measured tension outside the limits (e.g. a snapped cable).
    MeasuredTensionOutOfRange,
    /// A measured tension far from the command (e.g. a motor that cannot deliver it).
    TensionTracking,
    /// The pose is outside the wrench-closure workspace margin.
    OutsideWorkspace,
    /// Tracking error above the limit.
    TrackingError,
    /// The controller refused the step (non-finite input or overflow).
    ControllerError,
    /// The tension distribution found no admissible tensions.
    TensionInfeasible,
    /// A commanded tension outside the limits.
    CommandOutOfRange,
}

impl FaultReason {
    /// Snake-case name for logs and CSV.
    pub fn name(self) -> &'static str {
        match self {
            Self::Started => "started",
            Self::Watchdog => "watchdog",
            Self::NonFiniteMeasurement => "non_finite_measurement",
            Self::ImplausibleJump => "implausible_jump",
            Self::Overspeed => "overspeed",
            Self::MeasuredTensionOutOfRange => "measured_tension_out_of_range",
            Self::TensionTracking => "tension_tracking",
            Self::OutsideWorkspace => "outside_workspace",
            Self::TrackingError => "tracking_error",
            Self::ControllerError => "controller_error",
            Self::TensionInfeasible => "tension_infeasible",
            Self::CommandOutOfRange => "command_out_of_range",
        }
    }
}

/// One state change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// Time of the change (s), as passed by the caller.
    pub time: Real,
    /// State before.
    pub from: SupervisorState,
    /// State after.
    pub to: SupervisorState,
    /// Why.
    pub reason: FaultReason,
}

/// What one supervised period did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupervisorReport {
    /// State after this period.
    pub state: SupervisorState,
    /// The fault that tripped in this period, if any.
    pub tripped: Option<FaultReason>,
    /// Whether the tension rate limit changed the output.
    pub rate_limited: bool,
    /// Whether the controller was consulted this period.
    pub controlled: bool,
    /// Wrench-closure margin of the measured pose (model), when it was checked.
    pub closure_margin: Option<Real>,
}

/// What the supervisor is told each period.
#[derive(Clone, Copy, Debug)]
pub struct SupervisorInput<'a, const N: usize> {
    /// Time (s).
    pub time: Real,
    /// Control period (s).
    pub dt: Real,
    /// The measurement, `None` if it did not arrive.
    pub measurement: Option<&'a Measurement>,
    /// Measured cable tensions, if the robot has tension sensing.
    pub measured_tensions: Option<&'a Tensions<N>>,
    /// Desired pose at this time (for the tracking-error check).
    pub desired_pose: &'a Pose,
}

/// Capacity of the transition log (states are latched, so a run has at most two).
pub const MAX_TRANSITIONS: usize = 8;

/// The supervisor of one robot. See the module documentation.
#[derive(Clone, Debug)]
pub struct Supervisor<const N: usize> {
    config: SupervisorConfig,
    model: CableRobot<N>,
    state: SupervisorState,
    last_valid: Option<Measurement>,
    missing: u32,
    last_output: Option<Tensions<N>>,
    trip_tensions: Tensions<N>,
    trip_time: Real,
    hold_pose: Pose,
    hold_target: Tensions<N>,
    log: [Option<Transition>; MAX_TRANSITIONS],
    log_len: usize,
}

impl<const N: usize> Supervisor<N> {
    /// A supervisor for the robot the controller believes in (`model`).
    pub fn new(
        config: SupervisorConfig,
        model: CableRobot<N>,
    ) -> Result<Self, SupervisorConfigError> {
        config.validate()?;
        let floor = model.tension_min;
        Ok(Self {
            config,
            model,
            state: SupervisorState::Ready,
            last_valid: None,
            missing: 0,
            last_output: None,
            trip_tensions: Tensions::<N>::repeat(floor),
            trip_time: 0.0,
            hold_pose: Pose::zeros(),
            hold_target: Tensions::<N>::repeat(floor),
            log: [None; MAX_TRANSITIONS],
            log_len: 0,
        })
    }

    /// The limits.
    pub fn config(&self) -> &SupervisorConfig {
        &self.config
    }

    /// Current state.
    pub fn state(&self) -> SupervisorState {
        self.state
    }

    /// The transitions so far, oldest first.
    pub fn transitions(&self) -> impl Iterator<Item = &Transition> {
        self.log.iter().take(self.log_len).flatten()
    }

    /// The first fault and its time, if any tripped.
    pub fn first_fault(&self) -> Option<(Real, FaultReason)> {
        self.transitions()
            .find(|t| t.to == SupervisorState::Holding)
            .map(|t| (t.time, t.reason))
    }

    fn record(&mut self, time: Real, to: SupervisorState, reason: FaultReason) {
        if self.log_len < MAX_TRANSITIONS {
            self.log[self.log_len] = Some(Transition {
                time,
                from: self.state,
                to,
                reason,
            });
            self.log_len += 1;
        }
        self.state = to;
    }

    /// Ready to Running at `time` (s).
    pub fn start(&mut self, time: Real) {
        if self.state == SupervisorState::Ready {
            self.record(time, SupervisorState::Running, FaultReason::Started);
        }
    }

    /// Back to Ready, forgetting history (an operator's acknowledgement).
    pub fn reset(&mut self) {
        self.state = SupervisorState::Ready;
        self.last_valid = None;
        self.missing = 0;
        self.last_output = None;
        self.log = [None; MAX_TRANSITIONS];
        self.log_len = 0;
    }

    /// One period. `control` runs the controller and tension distribution on a checked
    /// measurement, given the model's kinematics at its pose (only while Running); `out`
    /// receives the tensions to send (N).
    pub fn step(
        &mut self,
        input: &SupervisorInput<'_, N>,
        control: impl FnOnce(&Measurement, &Kinematics<N>) -> Result<Tensions<N>, FaultReason>,
        out: &mut Tensions<N>,
    ) -> SupervisorReport {
        let mut report = SupervisorReport {
            state: self.state,
            tripped: None,
            rate_limited: false,
            controlled: false,
            closure_margin: None,
        };
        if self.state == SupervisorState::Running {
            match self.check(input) {
                Err(reason) => self.trip(input, reason, &mut report),
                Ok(None) => {
                    // measurement missing but watchdog not expired: hold the last command,
                    // or the lowest tensions if there was none yet
                    *out = self
                        .last_output
                        .unwrap_or(Tensions::<N>::repeat(self.model.tension_min));
                }
                Ok(Some((m, kin, margin))) => {
                    report.controlled = true;
                    report.closure_margin = Some(margin);
                    match control(&m, &kin).and_then(|t| self.check_command(&t).map(|()| t)) {
                        Err(reason) => self.trip(input, reason, &mut report),
                        Ok(tensions) => {
                            let limited = self.rate_limit(&tensions, input.dt);
                            report.rate_limited = limited != tensions;
                            *out = limited;
                            self.last_output = Some(limited);
                            self.last_valid = Some(m);
                        }
                    }
                }
            }
        }
        if self.state != SupervisorState::Running {
            self.hold(input, out);
        }
        report.state = self.state;
        report
    }

    /// Checks 1-6; `Ok(None)` when the measurement is missing within the watchdog.
    fn check(
        &mut self,
        input: &SupervisorInput<'_, N>,
    ) -> Result<Option<(Measurement, Kinematics<N>, Real)>, FaultReason> {
        let c = &self.config;
        let Some(m) = input.measurement else {
            self.missing += 1;
            return if self.missing > c.watchdog_periods {
                Err(FaultReason::Watchdog)
            } else {
                Ok(None)
            };
        };
        self.missing = 0;
        let finite = m
            .pose
            .iter()
            .chain(m.velocity.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(FaultReason::NonFiniteMeasurement);
        }
        if let Some(prev) = &self.last_valid {
            let d = m.pose - prev.pose;
            let reach = c.max_speed * input.dt * (1 + self.missing) as Real + c.jump_allowance;
            let turn = c.max_angular_speed * input.dt + c.jump_allowance;
            if d.xy().norm() > reach || d.z.abs() > turn {
                return Err(FaultReason::ImplausibleJump);
            }
        }
        if m.velocity.xy().norm() > c.max_speed || m.velocity.z.abs() > c.max_angular_speed {
            return Err(FaultReason::Overspeed);
        }
        if let Some(measured) = input.measured_tensions {
            let tol = c.tension_tolerance;
            let low = c.slack_tension.min(self.model.tension_min);
            if measured
                .iter()
                .any(|&t| !(t >= low && t <= self.model.tension_max + tol))
            {
                return Err(FaultReason::MeasuredTensionOutOfRange);
            }
            if let Some(last) = &self.last_output {
                if (measured - last).amax() > tol {
                    return Err(FaultReason::TensionTracking);
                }
            }
        }
        let kin = self
            .model
            .kinematics(&m.pose)
            .map_err(|_| FaultReason::OutsideWorkspace)?;
        let margin = wrench_closure_margin(&kin).unwrap_or(Real::NEG_INFINITY);
        if !(margin >= c.min_closure_margin) {
            return Err(FaultReason::OutsideWorkspace);
        }
        if (m.pose - input.desired_pose).xy().norm() > c.max_position_error {
            return Err(FaultReason::TrackingError);
        }
        Ok(Some((*m, kin, margin)))
    }

    fn check_command(&self, t: &Tensions<N>) -> Result<(), FaultReason> {
        let (lo, hi) = (self.model.tension_min, self.model.tension_max);
        if t.iter().all(|&v| v >= lo && v <= hi) {
            Ok(())
        } else {
            Err(FaultReason::CommandOutOfRange)
        }
    }

    fn rate_limit(&self, t: &Tensions<N>, dt: Real) -> Tensions<N> {
        match &self.last_output {
            None => *t,
            Some(last) => {
                let step = self.config.max_tension_rate * dt;
                t.zip_map(last, |v, l| v.clamp(l - step, l + step))
            }
        }
    }

    fn trip(
        &mut self,
        input: &SupervisorInput<'_, N>,
        reason: FaultReason,
        report: &mut SupervisorReport,
    ) {
        report.tripped = Some(reason);
        self.record(input.time, SupervisorState::Holding, reason);
        self.trip_time = input.time;
        // without a previous command the ramp starts from the lowest tensions
        let floor = Tensions::<N>::repeat(self.model.tension_min);
        self.trip_tensions = self.last_output.unwrap_or(floor);
        self.hold_pose = match (&self.last_valid, input.measurement) {
            (Some(v), _) => v.pose,
            (None, Some(m)) if m.pose.iter().all(|v| v.is_finite()) => m.pose,
            _ => Pose::zeros(),
        };
        self.hold_target = self.trip_tensions;
        if let Some(t) = self.hold_tensions(
            &self.hold_pose,
            &crate::math::Twist::zeros(),
            &self.hold_pose,
        ) {
            self.hold_target = t;
        }
    }

    /// The hold command at measured pose `q`, velocity `v`, holding `target`.
    fn hold_tensions(
        &self,
        q: &Pose,
        v: &crate::math::Twist,
        target: &Pose,
    ) -> Option<Tensions<N>> {
        let kin = self.model.kinematics(q).ok()?;
        let c = &self.config;
        let tau0: Wrench = -self.model.gravity_wrench()
            + c.hold_stiffness.component_mul(&(q - target))
            + c.hold_damping.component_mul(v);
        distribute(
            &kin,
            &tau0,
            self.model.tension_min,
            self.model.tension_max,
            TensionMethod::Bounded,
        )
        .ok()
        .map(|s| s.tensions)
    }

    fn hold(&mut self, input: &SupervisorInput<'_, N>, out: &mut Tensions<N>) {
        if let Some(m) = input.measurement {
            let finite = m
                .pose
                .iter()
                .chain(m.velocity.iter())
                .all(|v| v.is_finite());
            if finite {
                if let Some(t) = self.hold_tensions(&m.pose, &m.velocity, &self.hold_pose) {
                    self.hold_target = t;
                }
            }
        }
        if self.state == SupervisorState::Ready {
            *out = self.hold_target;
            return;
        }
        let s = ((input.time - self.trip_time) / self.config.hold_ramp_time).clamp(0.0, 1.0);
        *out = self.trip_tensions * (1.0 - s) + self.hold_target * s;
        self.last_output = Some(*out);
    }
}
