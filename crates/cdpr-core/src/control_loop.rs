//! One control period, defined once: [`ControlLoop`] owns the controller, the tension
//! distribution and the supervisor, and [`ControlLoop::step`] does exactly one period.
//! The simulator, the hardware runtime and the examples all call it; nothing else
//! composes a period.
//!
//! A period, with the supervisor (the default):
//!
//! 1. the supervisor checks the measurement (with its time of validity), the measured
//!    tensions and the tracking error (see [`crate::supervisor`]);
//! 2. while Running, the controller computes `tau0` (eq. (10) or (23)) and the distribution
//!    turns it into tensions (eq. (9) or the bounded programme) over the cables that have
//!    not failed; the supervisor checks the command and limits its rate;
//! 3. otherwise (Ready, Degraded, Holding) the supervisor's hold is sent.
//!
//! Without the supervisor ([`LoopConfig::supervisor`] `= None`, for studies of the bare law)
//! steps 1 and 3 are skipped: a valid measurement is controlled and distributed, a missing
//! one repeats the last command, and an error is reported in [`PeriodReport::error`] with
//! the last command repeated. The same code path runs in both modes.
//!
//! `step` allocates nothing, reads no clock (time comes in [`PeriodInput`]) and is
//! deterministic. The software supervisor is **not a certified safety function**.
//!
//! ```
//! use cdpr_core::prelude::*;
//! let robot = CableRobot::paper();
//! let controller = Controller::new(ControllerConfig::paper()).unwrap();
//! let mut control = ControlLoop::new(robot, controller, LoopConfig::default()).unwrap();
//! let q = Pose::new(0.0, 0.4, 0.0);
//! let mut out = PeriodOutput::default();
//! let input = PeriodInput {
//!     time: 0.0,
//!     dt: 1e-3,
//!     measurement: Some(TimedMeasurement::new(Measurement { pose: q, velocity: Twist::zeros() }, 0.0)),
//!     measured_tensions: None,
//!     applied_tensions: None,
//!     estop: false,
//!     desired: DesiredState { pose: q, ..Default::default() },
//! };
//! // before start: Ready holds the body where it was measured
//! let report = control.step(&input, &mut out);
//! assert_eq!(report.state, SupervisorState::Ready);
//! let kin = control.robot().kinematics(&q).unwrap();
//! assert!((kin.cable_wrench(&out.tensions) - control.robot().gravity_wrench()).norm() < 1e-6);
//! control.start(0.0);
//! ```

use crate::ConfigError;
use crate::ModelError;
use crate::closure::CableSet;
use crate::controller::{
    ControlError, ControlOutput, Controller, ControllerState, DesiredState, Measurement, StateError,
};
use crate::math::{Real, Tensions, Wrench};
use crate::robot::{CableRobot, Kinematics};
use crate::supervisor::{Checked, FaultReason, Supervisor, SupervisorConfig, SupervisorState};
use crate::tension::{
    TensionError, TensionMethod, TensionSolution, WarmStart, distribute_excluding,
};
use thiserror::Error;

/// How the loop distributes and whether it is supervised.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopConfig {
    /// Tension distribution. Default: [`TensionMethod::for_cables`] of the robot (the
    /// paper's method for 4 cables, the bounded one otherwise) when built by
    /// [`LoopConfig::for_robot`]; [`TensionMethod::Paper`] in `Default`.
    pub method: TensionMethod,
    /// The supervisor's limits; `None` runs the bare controller (no checks, no hold).
    pub supervisor: Option<SupervisorConfig>,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            method: TensionMethod::Paper,
            supervisor: Some(SupervisorConfig::default()),
        }
    }
}

impl LoopConfig {
    /// The default for a robot of `N` cables: its default method, supervised.
    pub fn for_robot<const N: usize>(_robot: &CableRobot<N>) -> Self {
        Self {
            method: TensionMethod::for_cables(N),
            supervisor: Some(SupervisorConfig::default()),
        }
    }
}

/// `tau0` with its assistance beyond weight support scaled down to at most `cap` (N).
///
/// The cables apply `-tau0`; its component `s` along the gravity wrench `G` (clamped to
/// `[0, |G|]`) holds the body's weight, and `tau0 + s G/|G|` is the assistance beyond it
/// (the split of `cdpr_sim::metrics::CycleMetrics::assistance_integral`). That part is
/// scaled to norm `cap` when larger; the weight support is kept.
///
/// ```
/// use cdpr_core::control_loop::cap_assistance;
/// use cdpr_core::math::Wrench;
/// let g = Wrench::new(0.0, 58.86, 0.0); // the 6 kg body's weight
/// // the cables hold the weight and push 10 N sideways: the push is capped, the hold kept
/// let tau0 = Wrench::new(10.0, -58.86, 0.0);
/// let capped = cap_assistance(&tau0, &g, 4.0);
/// assert!((capped - Wrench::new(4.0, -58.86, 0.0)).norm() < 1e-12);
/// assert_eq!(cap_assistance(&tau0, &g, 20.0), tau0);
/// ```
#[inline]
pub fn cap_assistance(tau0: &Wrench, gravity: &Wrench, cap: Real) -> Wrench {
    let g = gravity.norm();
    let (up, support) = if g > 0.0 {
        let up = gravity / g;
        (up, (-tau0).dot(&up).clamp(0.0, g))
    } else {
        (Wrench::zeros(), 0.0)
    };
    let beyond = tau0 + up * support;
    let n = beyond.norm();
    if n > cap {
        beyond * (cap / n) - up * support
    } else {
        *tau0
    }
}

/// How far the desired trajectory advances over a period that ran the law (the one rule of
/// the simulator, `serve` and `plant`: the trajectory stands still while the supervisor is
/// not controlling). `elapsed` is the time the period lasted on the session's clock: when
/// that is `dt` (to 0.1 ns, below the protocol's 1 ns resolution and above the rounding of
/// times up to days) the step is `dt` itself, so a served session advances its trajectory
/// exactly as the simulation does; otherwise the time that passed (a late or lost
/// measurement).
pub fn trajectory_step(elapsed: Real, dt: Real) -> Real {
    if (elapsed - dt).abs() <= 1e-10 {
        dt
    } else {
        elapsed
    }
}

/// A measurement and the time at which it was valid (s, on the caller's clock), so that
/// its age and the time between samples are measured, not guessed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimedMeasurement {
    /// Pose and twist.
    pub measurement: Measurement,
    /// Time of validity (s): when the sensor saw this state.
    pub valid_at: Real,
}

impl TimedMeasurement {
    /// A measurement valid at `valid_at` (s).
    pub fn new(measurement: Measurement, valid_at: Real) -> Self {
        Self {
            measurement,
            valid_at,
        }
    }
}

/// What one period is told.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PeriodInput<const N: usize> {
    /// Time of this period (s).
    pub time: Real,
    /// Control period (s), used by the controller's difference and adaptation steps.
    pub dt: Real,
    /// The newest measurement, `None` if none arrived this period.
    pub measurement: Option<TimedMeasurement>,
    /// Measured cable tensions (N), if the robot has tension sensing: what the cables
    /// applied in the previous period.
    pub measured_tensions: Option<Tensions<N>>,
    /// The command the robot applied when it measured `measured_tensions` (the one its
    /// echo names), for the tension-tracking check; `None`: the loop's previous output
    /// (a plant that applies every command within its period, as the simulator's).
    pub applied_tensions: Option<Tensions<N>>,
    /// The robot reports its hardware emergency stop pressed: the supervisor holds at once,
    /// from any state, with [`FaultReason::Estop`].
    pub estop: bool,
    /// The desired motion at `time`.
    pub desired: DesiredState,
}

/// What one period writes (caller-owned, reused).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodOutput<const N: usize> {
    /// Tensions to send to the motors (N).
    pub tensions: Tensions<N>,
    /// The controller's output of the last period it ran (see [`PeriodReport::controlled`]).
    pub control: ControlOutput,
}

impl<const N: usize> Default for PeriodOutput<N> {
    fn default() -> Self {
        Self {
            tensions: Tensions::<N>::zeros(),
            control: ControlOutput::default(),
        }
    }
}

/// Why the controller or the distribution refused a period (the detail behind a trip).
#[derive(Clone, Copy, Debug, Error, PartialEq)]
pub enum PeriodError {
    /// The controller refused the inputs.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// No admissible tensions realise the command.
    #[error(transparent)]
    Tension(#[from] TensionError),
    /// The model refused the measured pose.
    #[error(transparent)]
    Model(#[from] ModelError),
}

impl PeriodError {
    /// The supervisor's reason for this error.
    pub fn reason(&self) -> FaultReason {
        match self {
            Self::Control(_) => FaultReason::ControllerError,
            Self::Tension(_) => FaultReason::TensionInfeasible,
            Self::Model(_) => FaultReason::ModelError,
        }
    }
}

/// What one period did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodReport<const N: usize> {
    /// Supervisor state after this period (`Running` throughout without a supervisor).
    pub state: SupervisorState,
    /// The fault that tripped in this period, if any.
    pub tripped: Option<FaultReason>,
    /// The controller's or distribution's error behind a trip (or, unsupervised, the
    /// error of this period).
    pub error: Option<PeriodError>,
    /// Whether the controller ran and its command was sent.
    pub controlled: bool,
    /// Whether the paper method clamped a tension at `tau_max`.
    pub saturated: bool,
    /// Whether the tension rate limit changed the output.
    pub rate_limited: bool,
    /// Cables left out of the allocation (lost or declared failed).
    pub failed_cables: CableSet,
    /// Whether the hold found admissible tensions (true when not holding).
    pub hold_feasible: bool,
    /// Age of the measurement at this period (s), if one arrived.
    pub measurement_age: Option<Real>,
    /// The model's kinematics at the measured pose, when the controller ran.
    pub kinematics: Option<Kinematics<N>>,
    /// Tension factor of the measured pose over the remaining cables, when checked.
    pub closure_margin: Option<Real>,
}

/// Why a loop could not be built.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum LoopError {
    /// The robot is not physical.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A supervisor limit is bad.
    #[error(transparent)]
    Supervisor(#[from] ConfigError),
    /// The method does not fit the robot.
    #[error(transparent)]
    Method(TensionError),
}

/// Everything the loop remembers, to save and restore (allocates; not for the loop).
#[derive(Clone, Debug)]
pub struct ControlLoopState<const N: usize> {
    /// The controller's weights and filters.
    pub controller: ControllerState,
    /// The supervisor, whole (fixed-size).
    pub supervisor: Option<Supervisor<N>>,
    /// The last command (unsupervised mode repeats it).
    pub last_command: Option<Tensions<N>>,
}

/// One control period of a cable robot. See the module documentation.
#[derive(Clone, Debug)]
pub struct ControlLoop<const N: usize> {
    robot: CableRobot<N>,
    controller: Controller,
    supervisor: Option<Supervisor<N>>,
    method: TensionMethod,
    last_command: Option<Tensions<N>>,
    warm: WarmStart,
    assist: Wrench,
    assist_bound: Option<Wrench>,
    /// A therapist's cap (N) on the assistance beyond weight support, with `G`.
    assistance_cap: Option<(Real, Wrench)>,
}

impl<const N: usize> ControlLoop<N> {
    /// A loop for `robot` (the model the controller believes in) around `controller`.
    /// Allocates here and never in [`ControlLoop::step`].
    /// The controller is given the robot's gravity wrench (the weight support of the laws
    /// other than `aan` and `pd`).
    pub fn new(
        robot: CableRobot<N>,
        mut controller: Controller,
        config: LoopConfig,
    ) -> Result<Self, LoopError> {
        robot.validate()?;
        controller.set_gravity_wrench(robot.gravity_wrench());
        if config.method == TensionMethod::Paper && N != 4 {
            return Err(LoopError::Method(TensionError::PaperNeedsFourCables(N)));
        }
        let supervisor = match config.supervisor {
            Some(c) => Some(Supervisor::new(c, robot.clone())?),
            None => None,
        };
        Ok(Self {
            robot,
            controller,
            supervisor,
            method: config.method,
            last_command: None,
            warm: WarmStart::default(),
            assist: Wrench::zeros(),
            assist_bound: None,
            assistance_cap: None,
        })
    }

    /// Sets an assistance wrench `tau_a` (N, N, N m) added to the law's command,
    /// `tau0 + tau_a`, from the next period on, until set again; zero by default (the
    /// paper's controller). For the AAN law the sum is clipped per component to the a
    /// priori bound of Remark 5, so an outer policy (a learned one, say) can shape the
    /// assistance but never command more than the bounded law could. It is an input, not
    /// part of [`ControlLoop::save`].
    pub fn set_assist(&mut self, assist: Wrench) {
        self.assist = assist.map(|v| if v.is_finite() { v } else { 0.0 });
        self.assist_bound = self.controller.command_bound();
    }

    /// Caps the assistance beyond weight support at `cap` (N, the norm of the wrench, as
    /// [`cap_assistance`] splits it), from the next period on; `None` (the default) leaves
    /// the law's command alone. A therapist's limit: the part of `tau0` that holds the
    /// body's weight is kept, the rest is scaled down to `cap`. Not part of
    /// [`ControlLoop::save`]. A cap that is not a positive number is ignored.
    pub fn set_assistance_cap(&mut self, cap: Option<Real>) {
        self.assistance_cap = cap
            .filter(|c| c.is_finite() && *c > 0.0)
            .map(|c| (c, self.robot.gravity_wrench()));
    }

    /// The robot model.
    pub fn robot(&self) -> &CableRobot<N> {
        &self.robot
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The controller, to restore weights before a run.
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }

    /// The supervisor, when supervised.
    pub fn supervisor(&self) -> Option<&Supervisor<N>> {
        self.supervisor.as_ref()
    }

    /// The tension method.
    pub fn method(&self) -> TensionMethod {
        self.method
    }

    /// The state (`Running` without a supervisor).
    pub fn state(&self) -> SupervisorState {
        self.supervisor
            .as_ref()
            .map_or(SupervisorState::Running, Supervisor::state)
    }

    /// Ready to Running at `time` (s).
    pub fn start(&mut self, time: Real) {
        if let Some(s) = &mut self.supervisor {
            s.start(time);
        }
    }

    /// Degraded or Holding back to Running (operator), lost cables excluded; the
    /// controller forgets its previous error rate (the next `e_ddot` is 0).
    pub fn resume(&mut self, time: Real) {
        if let Some(s) = &mut self.supervisor {
            s.resume(time);
            self.controller.reset_history();
        }
    }

    /// Running to Holding (operator).
    pub fn request_hold(&mut self, time: Real) {
        if let Some(s) = &mut self.supervisor {
            s.request_hold(time);
        }
    }

    /// Back to Ready (operator); the controller keeps its weights.
    pub fn reset(&mut self) {
        if let Some(s) = &mut self.supervisor {
            s.reset();
        }
        self.controller.reset_history();
        self.last_command = None;
    }

    /// A fault found outside the loop (cable lengths no pose explains, a clock fault, a
    /// failed link): Ready, Running or Degraded to Holding at `time` (s), as if a check
    /// had tripped; in Holding the reason is recorded once. Returns whether it was
    /// recorded (always false without a supervisor).
    pub fn external_fault(&mut self, time: Real, reason: FaultReason) -> bool {
        match &mut self.supervisor {
            Some(s) => s.external_fault(time, reason),
            None => false,
        }
    }

    /// Moves the pose `Ready` holds the body at (an approach to the start of the
    /// trajectory before [`ControlLoop::start`]); ignored in every other state.
    pub fn set_ready_target(&mut self, pose: crate::math::Pose) {
        if let Some(s) = &mut self.supervisor {
            s.set_ready_target(pose);
        }
    }

    /// Declares where the body rests when the session begins: until a pose is measured,
    /// the supervisor's hold carries the body's weight there (see
    /// [`Supervisor::set_start_pose`]). Without a supervisor it does nothing.
    pub fn set_start_pose(&mut self, pose: crate::math::Pose) {
        if let Some(s) = &mut self.supervisor {
            s.set_start_pose(pose);
        }
    }

    /// Declares cable `cable` (0-based) failed: it is left out of the allocation.
    pub fn declare_failed(&mut self, cable: usize) {
        if let Some(s) = &mut self.supervisor {
            s.declare_failed(cable);
        }
    }

    /// A copy of the state (allocates).
    pub fn save(&self) -> ControlLoopState<N> {
        ControlLoopState {
            controller: self.controller.state(),
            supervisor: self.supervisor.clone(),
            last_command: self.last_command,
        }
    }

    /// Restores a saved state of a loop with the same configuration.
    pub fn restore(&mut self, state: &ControlLoopState<N>) -> Result<(), StateError> {
        self.controller.restore(&state.controller)?;
        if let (Some(mine), Some(saved)) = (&mut self.supervisor, &state.supervisor) {
            *mine = saved.clone();
        }
        self.last_command = state.last_command;
        self.warm.reset();
        Ok(())
    }

    /// One control period: writes the tensions to send into `out` and says what happened.
    pub fn step(&mut self, input: &PeriodInput<N>, out: &mut PeriodOutput<N>) -> PeriodReport<N> {
        let mut report = PeriodReport {
            state: self.state(),
            tripped: None,
            error: None,
            controlled: false,
            saturated: false,
            rate_limited: false,
            failed_cables: CableSet::EMPTY,
            hold_feasible: true,
            measurement_age: input.measurement.map(|m| input.time - m.valid_at),
            kinematics: None,
            closure_margin: None,
        };
        let Self {
            robot,
            controller,
            supervisor,
            method,
            last_command,
            warm,
            assist,
            assist_bound,
            assistance_cap,
        } = self;
        let measured = input.measurement.as_ref().map(|m| &m.measurement);
        let mut law =
            |m: &Measurement, kin: &Kinematics<N>, failed: CableSet, out: &mut PeriodOutput<N>| {
                controller.step(input.dt, m, &input.desired, &mut out.control)?;
                if *assist != Wrench::zeros() {
                    let tau0 = out.control.tau0 + *assist;
                    out.control.tau0 = match assist_bound {
                        Some(b) => tau0.zip_map(b, |v, b| v.clamp(-b, b)),
                        None => tau0,
                    };
                }
                if let Some((cap, gravity)) = assistance_cap {
                    out.control.tau0 = cap_assistance(&out.control.tau0, gravity, *cap);
                }
                let mut sol: TensionSolution<N> = distribute_excluding(
                    kin,
                    &out.control.tau0,
                    robot.tension_min,
                    robot.tension_max,
                    *method,
                    failed,
                    Some(warm),
                )?;
                for i in failed.iter().filter(|&i| i < N) {
                    sol.tensions[i] = robot.tension_min;
                }
                Ok::<_, PeriodError>(sol)
            };
        let Some(sup) = supervisor else {
            // the bare controller: no checks, no hold
            let result = measured.map(|m| {
                let kin = robot.kinematics(&m.pose)?;
                law(m, &kin, CableSet::EMPTY, out).map(|s| (s, kin))
            });
            match result {
                Some(Ok((sol, kin))) => {
                    out.tensions = sol.tensions;
                    *last_command = Some(sol.tensions);
                    report.controlled = true;
                    report.saturated = sol.saturated;
                    report.kinematics = Some(kin);
                }
                other => {
                    if let Some(Err(e)) = other {
                        report.error = Some(e);
                    }
                    out.tensions = last_command.unwrap_or(Tensions::<N>::repeat(robot.tension_min));
                }
            }
            return report;
        };
        let timed = input
            .measurement
            .as_ref()
            .map(|m| (&m.measurement, m.valid_at));
        // the robot's E-stop holds from any state, at once
        if input.estop && sup.fault(input.time, FaultReason::Estop, measured) {
            report.tripped = Some(FaultReason::Estop);
        }
        // outside Running the watchdog still watches the link
        if sup.state() != SupervisorState::Running {
            if let Some(reason) = sup.watch(input.time, input.dt, timed) {
                report.tripped = Some(reason);
                sup.fault(input.time, reason, None);
            }
        }
        if sup.state() == SupervisorState::Running {
            match sup.check(
                input.time,
                input.dt,
                timed,
                input.measured_tensions.as_ref(),
                input.applied_tensions.as_ref(),
                &input.desired.pose,
            ) {
                Err(reason) => {
                    report.tripped = Some(reason);
                    sup.trip(input.time, reason, measured);
                }
                Ok(Checked::Missing) => sup.repeat_last(&mut out.tensions),
                Ok(Checked::CablesLost(lost)) => {
                    report.tripped = Some(FaultReason::CableLost);
                    sup.lose_cables(input.time, lost);
                }
                Ok(Checked::Valid(valid, kin, margin)) => {
                    report.kinematics = Some(kin);
                    report.closure_margin = Some(margin);
                    let failed = sup.failed_cables();
                    match law(&valid.measurement, &kin, failed, out) {
                        Err(e) => {
                            report.error = Some(e);
                            report.tripped = Some(e.reason());
                            sup.trip(input.time, e.reason(), measured);
                        }
                        Ok(sol) => match sup.check_command(&sol.tensions) {
                            Err(reason) => {
                                report.tripped = Some(reason);
                                sup.trip(input.time, reason, measured);
                            }
                            Ok(()) => {
                                report.rate_limited = sup.pass(
                                    &valid,
                                    input.time,
                                    input.dt,
                                    &sol.tensions,
                                    &mut out.tensions,
                                );
                                report.controlled = true;
                                report.saturated = sol.saturated;
                            }
                        },
                    }
                }
            }
        }
        if sup.state() != SupervisorState::Running {
            report.hold_feasible = sup.hold(input.time, input.dt, measured, &mut out.tensions);
        }
        report.state = sup.state();
        report.failed_cables = sup.failed_cables();
        report
    }
}
