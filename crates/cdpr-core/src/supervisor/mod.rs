//! The supervisor: the checks that stand between the controller and the motors, and the
//! safe hold it moves the robot to on a fault. It is run by [`crate::control_loop::ControlLoop`]
//! every control period; it is a software layer, **not a certified safety function**: a
//! robot with a person in it needs a hardware emergency stop and brakes as well.
//!
//! Checks while running, in order, each with a limit in [`SupervisorConfig`]:
//!
//! 1. a fresh measurement arrived: one older than `max_measurement_age`, or stamped before
//!    the last one, counts as missing; the watchdog trips when no fresh measurement has
//!    arrived for more than `watchdog_periods` control periods (elapsed time, not a count);
//! 2. it is finite and plausible: the pose moved at most `max_speed * elapsed +
//!    jump_allowance` (and `max_angular_speed * elapsed + jump_allowance` in phi), where
//!    `elapsed` is the time between the two measurements' times of validity, so a gap of
//!    lost samples widens the allowance as it should;
//! 3. body speed within `max_speed` and `max_angular_speed`;
//! 4. measured cable tensions (load cells or motor current, when available): a non-finite
//!    reading is a broken sensor (`non_finite_measurement`, never a lost cable); one below
//!    `slack_tension` is a **lost cable** (snapped or slack); one above
//!    `tau_max + tension_tolerance` is out of range; one further than `tension_tolerance`
//!    from the command the robot applied (named by its echo, else the previous output),
//!    passed through the motors' first-order lag `actuator_time_constant`, is a motor
//!    that cannot deliver;
//! 5. the pose inside the wrench-closure workspace of the remaining cables with tension
//!    factor at least `min_closure_margin` (see [`crate::closure`]);
//! 6. position tracking error below `max_position_error`;
//! 7. the controller and tension distribution succeeded and the tensions are inside the
//!    limits; then the tension rate is limited to `max_tension_rate` (reported, not a fault).
//!
//! In every state, before the checks: the robot's E-stop ([`FaultReason::Estop`]) holds at
//! once from any state, and outside Running the watchdog still runs (a fresh, finite
//! measurement is an arrival; a silent or NaN-only robot trips [`FaultReason::Watchdog`]
//! once, recorded as Holding to Holding when already holding). Faults found outside the
//! loop ([`Supervisor::external_fault`]) hold from any state as well.
//!
//! States ([`SupervisorState`]):
//! - `Ready` (before `start`): holds the body where it was first measured (gravity plus a
//!   stiff servo to that pose), never toward an arbitrary pose. Before any measurement it
//!   carries the body's weight at the session's declared start pose
//!   ([`Supervisor::set_start_pose`]: where the body rests when the session begins), and
//!   without one it sends the lowest tensions and reports the hold infeasible, so that the
//!   runtime hands the robot its brakes (END). [`Supervisor::set_ready_target`] moves that
//!   pose (an approach to the start of the trajectory). At `start` the command passes from this
//!   hold to the law's along `start_ramp_time`, so the first command never drops the body.
//! - `Running`: the controller's tensions pass through the checks. Cables named in
//!   [`Supervisor::failed_cables`] are left out of the allocation (degraded operation).
//! - `Degraded`: a cable was lost and the remaining cables can still hold the body: they
//!   hold it, the lost cable excluded. An operator may `resume` into degraded operation.
//!   Should the hold become infeasible later, the state moves on to `Holding`.
//! - `Holding`: any other fault (or a lost cable the remaining cables cannot survive):
//!   ramp, within `hold_ramp_time`, from the tensions at the trip to the hold of the last
//!   valid pose, `tau0 = -G + K_hold (q - q_hold) + D_hold q_dot + I_hold int (q - q_hold) dt`,
//!   by the bounded method. Without any measured pose the hold is the weight at the declared
//!   start pose (open loop: the runtime ends such a session within the watchdog).
//!   When no admissible hold exists the report says so. Failed cables are sent `tau_min`.
//!
//! `Degraded` and `Holding` are latched until [`Supervisor::resume`] or [`Supervisor::reset`].
//! Every transition is recorded with its time and reason. Allocation-free.

use crate::ConfigError;
use crate::closure::{CableSet, TensionFactor};
use crate::controller::Measurement;
use crate::math::{Pose, Real, Tensions, Vector3};
use crate::robot::{CableRobot, Kinematics};
use crate::tension::WarmStart;

mod config;
mod hold;
mod state;

pub use config::SupervisorConfig;
pub use state::{FaultReason, MAX_TRANSITIONS, SupervisorState, Transition};

/// A measurement as it reached the supervisor: the reading and when it was valid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Valid {
    pub measurement: Measurement,
    pub valid_at: Real,
}

/// What the checks concluded for a period.
pub(crate) enum Checked<const N: usize> {
    /// No fresh measurement, within the watchdog.
    Missing,
    /// A checked measurement, its kinematics and tension factor.
    Valid(Valid, Kinematics<N>, Real),
    /// Cables found slack: degrade or hold.
    CablesLost(CableSet),
}

/// The supervisor of one robot. See the module documentation.
#[derive(Clone, Debug)]
pub struct Supervisor<const N: usize> {
    config: SupervisorConfig,
    model: CableRobot<N>,
    state: SupervisorState,
    last_valid: Option<Valid>,
    last_arrival: Option<Real>,
    last_output: Option<Tensions<N>>,
    trip_tensions: Tensions<N>,
    trip_time: Real,
    hold_pose: Option<Pose>,
    /// Where the body rests when the session begins (declared, not measured): the hold's
    /// pose while no pose was ever measured.
    start_pose: Option<Pose>,
    hold_target: Tensions<N>,
    hold_feasible: bool,
    hold_integral: Vector3,
    failed: CableSet,
    factor: TensionFactor,
    hold_warm: WarmStart,
    log: [Option<Transition>; MAX_TRANSITIONS],
    log_len: usize,
    log_dropped: u32,
    /// The applied command through the actuator lag: what the load cells should show.
    expected: Option<Tensions<N>>,
    /// The watchdog tripped outside Running and no fresh measurement came since.
    silent: bool,
    /// The last output of `Ready`, to ramp from at `start`.
    ready_output: Option<Tensions<N>>,
    /// The start ramp: from these tensions, since this time.
    ramp_from: Option<(Tensions<N>, Real)>,
}

impl<const N: usize> Supervisor<N> {
    /// A supervisor for the robot the controller believes in (`model`).
    pub fn new(config: SupervisorConfig, model: CableRobot<N>) -> Result<Self, ConfigError> {
        config.validate()?;
        let floor = model.tension_min;
        Ok(Self {
            config,
            model,
            state: SupervisorState::Ready,
            last_valid: None,
            last_arrival: None,
            last_output: None,
            trip_tensions: Tensions::<N>::repeat(floor),
            trip_time: 0.0,
            hold_pose: None,
            start_pose: None,
            hold_target: Tensions::<N>::repeat(floor),
            hold_feasible: true,
            hold_integral: Vector3::zeros(),
            failed: CableSet::EMPTY,
            factor: TensionFactor::new(),
            hold_warm: WarmStart::default(),
            log: [None; MAX_TRANSITIONS],
            log_len: 0,
            log_dropped: 0,
            expected: None,
            silent: false,
            ready_output: None,
            ramp_from: None,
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

    /// Cables left out of the allocation (lost or declared failed).
    pub fn failed_cables(&self) -> CableSet {
        self.failed
    }

    /// The pose the hold servoes to (Ready, Degraded, Holding), once known.
    pub fn hold_pose(&self) -> Option<Pose> {
        self.hold_pose
    }

    /// The transitions so far, oldest first.
    pub fn transitions(&self) -> impl Iterator<Item = &Transition> {
        self.log.iter().take(self.log_len).flatten()
    }

    /// Transitions that happened after the log was full (the log keeps the first
    /// [`MAX_TRANSITIONS`]; the first fault is always among them).
    pub fn transitions_dropped(&self) -> u32 {
        self.log_dropped
    }

    /// The reason of the newest transition in the log, if any.
    fn last_reason(&self) -> Option<FaultReason> {
        self.log[..self.log_len]
            .last()
            .copied()
            .flatten()
            .map(|t| t.reason)
    }

    /// The first fault (a transition to Degraded or Holding) and its time, if any tripped.
    pub fn first_fault(&self) -> Option<(Real, FaultReason)> {
        self.transitions()
            .find(|t| matches!(t.to, SupervisorState::Holding | SupervisorState::Degraded))
            .map(|t| (t.time, t.reason))
    }

    fn record(&mut self, time: Real, to: SupervisorState, reason: FaultReason, cables: CableSet) {
        if self.log_len < MAX_TRANSITIONS {
            self.log[self.log_len] = Some(Transition {
                time,
                from: self.state,
                to,
                reason,
                cables,
            });
            self.log_len += 1;
        } else {
            self.log_dropped = self.log_dropped.saturating_add(1);
        }
        self.state = to;
    }

    /// Ready to Running at `time` (s).
    pub fn start(&mut self, time: Real) {
        if self.state == SupervisorState::Ready {
            self.last_arrival = Some(time);
            self.expected = None;
            // a loop that held the body in Ready hands over to the law along a ramp
            self.ramp_from = self
                .ready_output
                .filter(|_| self.config.start_ramp_time > 0.0)
                .map(|t| (t, time));
            self.record(
                time,
                SupervisorState::Running,
                FaultReason::Started,
                CableSet::EMPTY,
            );
        }
    }

    /// Degraded or Holding back to Running at `time` (s), an operator's decision: lost
    /// cables stay out of the allocation, the jump check starts afresh.
    pub fn resume(&mut self, time: Real) {
        if matches!(
            self.state,
            SupervisorState::Degraded | SupervisorState::Holding
        ) {
            self.last_valid = None;
            self.last_arrival = Some(time);
            self.expected = None;
            self.silent = false;
            self.record(
                time,
                SupervisorState::Running,
                FaultReason::Resumed,
                CableSet::EMPTY,
            );
        }
    }

    /// Running to Holding at `time` (s), an operator's request.
    pub fn request_hold(&mut self, time: Real) {
        if self.state == SupervisorState::Running {
            self.enter_hold(time, SupervisorState::Holding, FaultReason::OperatorHold);
        }
    }

    /// Declares a cable (0-based) failed: it is left out of every allocation from now on.
    pub fn declare_failed(&mut self, cable: usize) {
        if cable < N {
            self.failed = self.failed.with(cable);
        }
    }

    /// Back to Ready, forgetting history, the hold pose and failed cables (an operator's
    /// acknowledgement).
    pub fn reset(&mut self) {
        let floor = self.model.tension_min;
        self.state = SupervisorState::Ready;
        self.last_valid = None;
        self.last_arrival = None;
        self.last_output = None;
        self.hold_pose = None;
        self.hold_target = Tensions::<N>::repeat(floor);
        self.hold_feasible = true;
        self.hold_integral = Vector3::zeros();
        self.failed = CableSet::EMPTY;
        self.hold_warm.reset();
        self.log = [None; MAX_TRANSITIONS];
        self.log_len = 0;
        self.log_dropped = 0;
        self.expected = None;
        self.silent = false;
        self.ready_output = None;
        self.ramp_from = None;
        if let Some(t) = self.weight_at_start() {
            self.hold_target = t;
        }
    }

    /// Declares where the body rests when the session begins (a home fixture, or the
    /// emulator's initial pose): until a pose is measured, every hold carries the body's
    /// weight there instead of sending the lowest tensions (which drop it). Kept by
    /// [`Supervisor::reset`]; a non-finite pose is ignored.
    pub fn set_start_pose(&mut self, pose: Pose) {
        if pose.iter().all(|v| v.is_finite()) {
            self.start_pose = Some(pose);
            if self.hold_pose.is_none() {
                self.hold_target = self.weight_at_start().unwrap_or(self.hold_target);
            }
        }
    }

    /// The declared start pose, if any.
    pub fn start_pose(&self) -> Option<Pose> {
        self.start_pose
    }

    /// Moves the pose `Ready` holds the body at (the runtime's approach to the start of
    /// the trajectory); ignored in every other state.
    pub fn set_ready_target(&mut self, pose: Pose) {
        if self.state == SupervisorState::Ready && pose.iter().all(|v| v.is_finite()) {
            self.hold_pose = Some(pose);
        }
    }

    /// Whether the fresh-measurement rule accepts a measurement valid at `valid_at` at
    /// `time`: not older than `max_measurement_age`, not older than the last valid one.
    fn is_fresh(&self, time: Real, valid_at: Real) -> bool {
        let age = time - valid_at;
        let in_order = self.last_valid.is_none_or(|v| valid_at >= v.valid_at);
        age <= self.config.max_measurement_age && in_order
    }

    /// The watchdog outside Running (Ready, Degraded, Holding): a fresh, finite
    /// measurement is an arrival (a non-finite one counts as missing); returns
    /// [`FaultReason::Watchdog`] once when none arrived for more than `watchdog_periods`.
    pub(crate) fn watch(
        &mut self,
        time: Real,
        dt: Real,
        measurement: Option<(&Measurement, Real)>,
    ) -> Option<FaultReason> {
        let fresh =
            measurement.filter(|&(m, valid_at)| Self::finite(m) && self.is_fresh(time, valid_at));
        if fresh.is_some() {
            self.last_arrival = Some(time);
            self.silent = false;
            return None;
        }
        let since = self.last_arrival?;
        if !self.silent && time - since > (self.config.watchdog_periods as Real + 0.5) * dt {
            self.silent = true;
            return Some(FaultReason::Watchdog);
        }
        None
    }

    /// A fault in any state: Ready, Running and Degraded go to Holding; in Holding the
    /// reason is recorded (once while it repeats). Returns whether it was recorded.
    pub(crate) fn fault(
        &mut self,
        time: Real,
        reason: FaultReason,
        measured: Option<&Measurement>,
    ) -> bool {
        match self.state {
            SupervisorState::Holding => {
                if self.last_reason() == Some(reason) {
                    return false;
                }
                self.record(time, SupervisorState::Holding, reason, CableSet::EMPTY);
                true
            }
            _ => {
                self.trip(time, reason, measured);
                true
            }
        }
    }

    fn finite(m: &Measurement) -> bool {
        m.pose
            .iter()
            .chain(m.velocity.iter())
            .all(|v| v.is_finite())
    }

    /// Checks 1-6 while Running.
    pub(crate) fn check(
        &mut self,
        time: Real,
        dt: Real,
        measurement: Option<(&Measurement, Real)>,
        measured_tensions: Option<&Tensions<N>>,
        applied: Option<&Tensions<N>>,
        desired_pose: &Pose,
    ) -> Result<Checked<N>, FaultReason> {
        let fresh = measurement.filter(|&(_, valid_at)| self.is_fresh(time, valid_at));
        let c = &self.config;
        let Some((m, valid_at)) = fresh else {
            let since = self.last_arrival.unwrap_or(time);
            // half a period of slack absorbs round-off in the caller's clock
            return if time - since > (c.watchdog_periods as Real + 0.5) * dt {
                // one trip for one silence: the hold's watchdog (`watch`) takes it from here
                // and trips again only after a measurement arrived (it tripped twice)
                self.silent = true;
                Err(FaultReason::Watchdog)
            } else {
                Ok(Checked::Missing)
            };
        };
        if !Self::finite(m) {
            return Err(FaultReason::NonFiniteMeasurement);
        }
        if let Some(prev) = &self.last_valid {
            let elapsed = (valid_at - prev.valid_at).max(0.0);
            let d = m.pose - prev.measurement.pose;
            let reach = c.max_speed * elapsed + c.jump_allowance;
            let turn = c.max_angular_speed * elapsed + c.jump_allowance;
            if d.xy().norm() > reach || d.z.abs() > turn {
                return Err(FaultReason::ImplausibleJump);
            }
        }
        if m.velocity.xy().norm() > c.max_speed || m.velocity.z.abs() > c.max_angular_speed {
            return Err(FaultReason::Overspeed);
        }
        if let Some(measured) = measured_tensions {
            // a NaN reading is a broken sensor, not a slack cable
            if !measured.iter().all(|t| t.is_finite()) {
                return Err(FaultReason::NonFiniteMeasurement);
            }
            let tol = c.tension_tolerance;
            let mut lost = CableSet::EMPTY;
            for (i, &t) in measured.iter().enumerate() {
                if self.failed.contains(i) {
                    continue;
                }
                if !(t >= c.slack_tension.min(self.model.tension_min)) {
                    lost = lost.with(i);
                } else if !(t <= self.model.tension_max + tol) {
                    return Err(FaultReason::MeasuredTensionOutOfRange);
                }
            }
            if !lost.is_empty() {
                self.accept(m, valid_at, time);
                return Ok(Checked::CablesLost(lost));
            }
            // what the robot applied (its echo names the command), else the last output
            if let Some(reference) = applied.or(self.last_output.as_ref()).copied() {
                let expected = lagged(
                    &mut self.expected,
                    c.actuator_time_constant,
                    &reference,
                    measured,
                    dt,
                );
                let off = (0..N)
                    .any(|i| !self.failed.contains(i) && (measured[i] - expected[i]).abs() > tol);
                if off {
                    return Err(FaultReason::TensionTracking);
                }
            }
        }
        let kin = self
            .model
            .kinematics(&m.pose)
            .map_err(|_| FaultReason::OutsideWorkspace)?;
        let margin = self
            .factor
            .compute(&kin, self.failed)
            .unwrap_or(Real::NEG_INFINITY);
        if !(margin >= c.min_closure_margin) {
            return Err(FaultReason::OutsideWorkspace);
        }
        if (m.pose - desired_pose).xy().norm() > c.max_position_error {
            return Err(FaultReason::TrackingError);
        }
        Ok(Checked::Valid(
            Valid {
                measurement: *m,
                valid_at,
            },
            kin,
            margin,
        ))
    }

    fn accept(&mut self, m: &Measurement, valid_at: Real, time: Real) {
        self.last_valid = Some(Valid {
            measurement: *m,
            valid_at,
        });
        self.last_arrival = Some(time);
    }

    /// Check 7 on the distributed command: every active cable inside the limits.
    pub(crate) fn check_command(&self, t: &Tensions<N>) -> Result<(), FaultReason> {
        let (lo, hi) = (self.model.tension_min, self.model.tension_max);
        if (0..N).all(|i| self.failed.contains(i) || (t[i] >= lo && t[i] <= hi)) {
            Ok(())
        } else {
            Err(FaultReason::CommandOutOfRange)
        }
    }

    /// Accepts the period's command: rate-limits it into `out`; returns whether the limit
    /// acted. Remembers the measurement as the last valid one.
    pub(crate) fn pass(
        &mut self,
        valid: &Valid,
        time: Real,
        dt: Real,
        command: &Tensions<N>,
        out: &mut Tensions<N>,
    ) -> bool {
        // the start ramp: from Ready's hold to the law's command
        let blended;
        let command = match self.ramp_from {
            Some((from, since)) => {
                let s = ((time - since) / self.config.start_ramp_time).clamp(0.0, 1.0);
                if s >= 1.0 {
                    self.ramp_from = None;
                }
                blended = from * (1.0 - s) + command * s;
                &blended
            }
            None => command,
        };
        let limited = match &self.last_output {
            None => *command,
            Some(last) => {
                let step = self.config.max_tension_rate * dt;
                command.zip_map(last, |v, l| v.clamp(l - step, l + step))
            }
        };
        *out = limited;
        self.last_output = Some(limited);
        self.accept(&valid.measurement, valid.valid_at, time);
        limited != *command
    }

    /// The command to repeat while a measurement is missing within the watchdog.
    pub(crate) fn repeat_last(&self, out: &mut Tensions<N>) {
        *out = self
            .last_output
            .unwrap_or(Tensions::<N>::repeat(self.model.tension_min));
    }

    /// A fault found outside the loop (estimation, the link, the robot's E-stop), in any
    /// state (see [`Supervisor::fault`]); returns whether it was recorded.
    pub fn external_fault(&mut self, time: Real, reason: FaultReason) -> bool {
        self.fault(time, reason, None)
    }
}

/// `applied` through the first-order actuator lag of time constant `tc` (s; the identity
/// without one), `expected` holding the filter's state; the lag starts from the first
/// `measured` tensions (the motors' state before the law is not known).
fn lagged<const N: usize>(
    expected: &mut Option<Tensions<N>>,
    tc: Real,
    applied: &Tensions<N>,
    measured: &Tensions<N>,
    dt: Real,
) -> Tensions<N> {
    if !(tc > 0.0) {
        return *applied;
    }
    let alpha = 1.0 - (-dt / tc).exp();
    // a period's measurement shows the command named by its echo after one period of the
    // lag: e_k = e_(k-1) + alpha (u_(k-1) - e_(k-1)), from the first measured
    let next = match *expected {
        None => *measured,
        Some(e) => e + (applied - e) * alpha,
    };
    *expected = Some(next);
    next
}
