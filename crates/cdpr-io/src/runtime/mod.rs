//! The control thread: receive, estimate, one [`ControlLoop::step`], send, and hand a record
//! of the period to the logging side through a lock-free queue. Nothing here allocates after
//! [`Runtime::new`], writes files or formats text.
//!
//! The session loop is a type, [`Runtime`], with one call per control period,
//! [`Runtime::period`]; [`run`] drives it on a thread with the record queue, the operator's
//! commands and a stop flag. Time comes from a [`Clock`] and datagrams from a
//! [`RobotLink`], so that a test can run a whole session in one process on a
//! [`crate::testing::MockClock`] against a [`crate::testing::FakeLink`].
//!
//! Two clocks:
//! - [`ClockMode::Robot`] (default, the FCI/FRI pattern): the robot sends a measurement every
//!   period and the controller answers each at once. A period without a measurement within
//!   1.5 periods runs without one; its time is the robot clock extrapolated on the PC's
//!   monotonic clock, so the supervisor's watchdog counts wall-clock periods.
//! - [`ClockMode::Own`]: for robots that only accept commands, `cdpr-aan` ticks on its own
//!   absolute deadlines and uses the newest measurement that arrived; the robot clock's
//!   offset and drift against the PC clock are tracked (see [`clock_watch`]).
//!
//! Before the gait: the loop starts in `Ready`, holding the body where it was first
//! measured, moves that hold toward the start of the trajectory at a bounded speed
//! ([`Approach`]) and starts the law once the body is there; the supervisor then blends
//! from the hold to the law's command over `start_ramp_time`.

mod clock_watch;
#[cfg(test)]
mod estimation_tests;
mod session;
#[cfg(test)]
pub(crate) mod tests;

pub use clock_watch::{ClockFault, ClockWatch};
pub use session::Runtime;

use crate::IoError;
use crate::link::{LinkStats, RobotLink};

use cdpr_core::control_loop::{ControlLoop, PeriodReport};
use cdpr_core::controller::{ControlOutput, DesiredState, Measurement};
use cdpr_core::estimate::EstimateError;
use cdpr_core::estimate::LengthEstimator;
use cdpr_core::math::{Lengths, Pose, Real, Tensions};
use cdpr_core::supervisor::{FaultReason, SupervisorState};
use hdrhistogram::Histogram;
use std::sync::atomic::{AtomicBool, Ordering};

/// The desired motion, sampled by the control thread (must not allocate).
pub trait Reference {
    /// The desired state at trajectory time `t` (s).
    fn desired(&self, t: Real) -> DesiredState;
}

/// A monotonic clock (ns), injectable so that a session runs in a test without real time.
pub trait Clock {
    /// Now, in ns since an arbitrary origin; never decreases.
    fn now_ns(&self) -> u64;
    /// Sleeps until `deadline_ns` (returns at once when it has passed).
    fn sleep_until(&mut self, deadline_ns: u64);
}

/// The operating system's monotonic clock, with absolute-deadline sleeps
/// (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`).
#[derive(Clone, Copy, Debug, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        crate::clock::monotonic_ns()
    }

    fn sleep_until(&mut self, deadline_ns: u64) {
        crate::clock::sleep_until_ns(deadline_ns);
    }
}

/// Who sets the period.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ClockMode {
    /// The robot's measurements clock the loop.
    #[default]
    Robot,
    /// `cdpr-aan` ticks on its own monotonic clock.
    Own,
}

/// How the pose is obtained.
#[derive(Clone, Debug)]
pub enum Sensing<const N: usize> {
    /// The robot measures pose and twist.
    Pose,
    /// Pose and twist are estimated from cable lengths and rates.
    Lengths(LengthEstimator<N>),
}

/// A command from the operator, applied at the start of the next period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Operator {
    /// Hold the body (Running to Holding).
    Hold,
    /// Back to Running from a hold.
    Resume,
    /// Back to Ready, forgetting the fault; the approach to the trajectory starts again.
    Reset,
    /// End the session: hold for the ramp time, then stop.
    Stop,
}

/// How the body is brought from where `Ready` first holds it to the start of the
/// trajectory before the law starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Approach {
    /// Speed of the hold target along the straight line (m/s).
    pub speed: Real,
    /// Angular speed of the hold target (rad/s).
    pub angular_speed: Real,
    /// The law starts when the body is this close to the start (m) ...
    pub tolerance: Real,
    /// ... and this close in orientation (rad).
    pub angular_tolerance: Real,
    /// Time allowed beyond the travel time at `speed` before the approach is given up
    /// ([`FaultReason::ApproachFailed`]) (s).
    pub settle_time: Real,
}

impl Default for Approach {
    /// 5 cm/s and 0.25 rad/s (slow enough for a person's leg), within 1 cm and 0.05 rad,
    /// 5 s to settle.
    fn default() -> Self {
        Self {
            speed: 0.05,
            angular_speed: 0.25,
            tolerance: 0.01,
            angular_tolerance: 0.05,
            settle_time: 5.0,
        }
    }
}

/// Settings of a session.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RuntimeConfig {
    /// Control period (s).
    pub dt: Real,
    /// Session length in session time (s): the loop stops after it.
    pub duration: Real,
    /// Who sets the period.
    pub clock: ClockMode,
    /// How long an ending session keeps sending the hold before END (s).
    pub stop_hold_time: Real,
    /// The approach to the start of the trajectory.
    pub approach: Approach,
    /// Largest step of the robot clock against the PC clock between two measurements (s);
    /// a larger one, forward or back, is a [`FaultReason::ClockFault`].
    pub clock_step_bound: Real,
    /// Largest relative difference between the robot's period (measured over its first
    /// [`clock_watch::PERIOD_SAMPLES`] periods) and `dt`.
    pub period_tolerance: Real,
    /// Measurements whose sequence number jumps further ahead than this are dropped
    /// (counted in [`LinkStats::sequence_jumps`]).
    pub sequence_window: u32,
    /// Where the body rests when the session begins (m, m, rad): until a pose is measured
    /// or estimated, the hold carries the body's weight there, and a robot that sends
    /// lengths has its first estimate started from it. `None`: nothing is declared, and
    /// before the first pose only the lowest tensions could be sent.
    pub start_pose: Option<Pose>,
}

impl RuntimeConfig {
    /// A session of `duration` s at period `dt` s on `clock`, with the documented defaults:
    /// a 50 ms END hold, the default [`Approach`], clock steps up to 20 ms, the robot's
    /// period within 5 % of `dt`, sequence jumps up to 50.
    pub fn new(dt: Real, duration: Real, clock: ClockMode) -> Self {
        Self {
            dt,
            duration,
            clock,
            stop_hold_time: 0.05,
            approach: Approach::default(),
            clock_step_bound: 0.02,
            period_tolerance: 0.05,
            sequence_window: 50,
            start_pose: None,
        }
    }
}

/// Everything one period did, for logs (fixed size, `Copy`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodRecord<const N: usize> {
    /// Session time of the period (s).
    pub time: Real,
    /// Trajectory time (s; frozen while not Running).
    pub trajectory_time: Real,
    /// The measurement's sequence number, if one arrived.
    pub sequence: Option<u32>,
    /// The robot's flags and status bits of that measurement (0 without one).
    pub robot_flags: u32,
    /// The measurement (measured or estimated) the period used.
    pub measurement: Option<Measurement>,
    /// The desired state.
    pub desired: DesiredState,
    /// The controller's output (stale when the report says it did not run).
    pub control: ControlOutput,
    /// What the loop's period reported (the same record the simulator keeps): the
    /// supervisor's state, a trip (here also one from the robot's clock or the link),
    /// whether the law ran, saturation, the rate limit, failed cables, the tension factor
    /// of the measured pose, whether the hold was admissible.
    pub report: PeriodReport<N>,
    /// Tensions sent (N).
    pub tensions: Tensions<N>,
    /// Tensions the robot measured (N).
    pub measured_tensions: Option<Tensions<N>>,
    /// Cable lengths the robot measured (m), when it sends lengths (the pose of
    /// `measurement` is then estimated from them).
    pub lengths: Option<Lengths<N>>,
    /// The command the robot says it applied (found by its echo), if known.
    pub applied_tensions: Option<Tensions<N>>,
    /// Wake latency (ns): own clock, how late the thread woke; robot clock, how far the
    /// arrival interval strayed from the period.
    pub wake_ns: u64,
    /// From the measurement's arrival to the command's send (ns).
    pub compute_ns: u64,
    /// From sending the previous command to receiving the measurement that echoes it (ns).
    pub round_trip_ns: Option<u64>,
}

/// Percentiles of one timing, in microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
    /// Samples.
    pub count: u64,
}

/// Timing of a session.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimingSummary {
    /// Wake latency (see [`PeriodRecord::wake_ns`]).
    pub wake_latency_us: Percentiles,
    /// Compute time, measurement in to command out.
    pub compute_us: Percentiles,
    /// Round trip, command out to the next measurement in.
    pub round_trip_us: Percentiles,
    /// Compute time of the very first period (us): everything is allocated before it.
    pub first_compute_us: f64,
    /// Periods whose command left more than one period after its measurement arrived
    /// (robot clock), or that woke more than half a period late (own clock).
    pub deadline_misses: u64,
    /// Commands the robot did not receive in time, from its echoes: a measurement whose
    /// echo is not the command that answered the measurement before it.
    pub late_by_echo: u64,
}

pub(crate) struct Timing {
    wake: Histogram<u64>,
    compute: Histogram<u64>,
    rtt: Histogram<u64>,
    first_compute_ns: Option<u64>,
    misses: u64,
    late_by_echo: u64,
}

impl Timing {
    pub(crate) fn new() -> Result<Self, IoError> {
        let h = || {
            let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
                .map_err(|e| IoError::Histogram(e.to_string()))?;
            // touch every bucket now, not in the first period
            h.record(1).ok();
            h.reset();
            Ok::<_, IoError>(h)
        };
        Ok(Self {
            wake: h()?,
            compute: h()?,
            rtt: h()?,
            first_compute_ns: None,
            misses: 0,
            late_by_echo: 0,
        })
    }

    fn summary(&self) -> TimingSummary {
        let p = |h: &Histogram<u64>| Percentiles {
            p50: h.value_at_quantile(0.5) as f64 / 1e3,
            p99: h.value_at_quantile(0.99) as f64 / 1e3,
            p999: h.value_at_quantile(0.999) as f64 / 1e3,
            max: h.max() as f64 / 1e3,
            count: h.len(),
        };
        TimingSummary {
            wake_latency_us: p(&self.wake),
            compute_us: p(&self.compute),
            round_trip_us: p(&self.rtt),
            first_compute_us: self.first_compute_ns.unwrap_or(0) as f64 / 1e3,
            deadline_misses: self.misses,
            late_by_echo: self.late_by_echo,
        }
    }
}

/// How a session ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    /// It ran its duration.
    Completed,
    /// The robot went silent (in any state) and the watchdog tripped; the hold ramp and
    /// END followed.
    Watchdog,
    /// The operator (or Ctrl-C, or a failure of the logging side) stopped it after a hold.
    Interrupted,
    /// The robot ended the session.
    RobotEnded,
    /// A fault that leaves nothing to control ended it after the hold: a clock fault, a
    /// failed link, or an approach that did not reach the trajectory.
    Fault(FaultReason),
    /// The robot sent cable lengths but no pose explained them for longer than the
    /// watchdog (before the first pose, or after the last good one): the hold at the last
    /// known pose (or the declared start pose) and END followed.
    EstimationFailed,
}

impl Ending {
    /// Lower-case name, as in summary.json.
    pub fn name(self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Watchdog => "watchdog",
            Self::Interrupted => "interrupted",
            Self::RobotEnded => "robot_ended",
            Self::Fault(_) => "fault",
            Self::EstimationFailed => "estimation_failed",
        }
    }
}

/// What a session returns.
#[derive(Debug)]
pub struct Outcome<const N: usize> {
    /// How it ended.
    pub ending: Ending,
    /// Session time of the last period (s).
    pub last_time: Real,
    /// Periods run.
    pub periods: u64,
    /// Link counters.
    pub link: LinkStats,
    /// Timing.
    pub timing: TimingSummary,
    /// Records the logging side could not take in time (the queue was full).
    pub records_dropped: u64,
    /// The robot's period measured over its first periods (s), if it sent enough.
    pub robot_period: Option<Real>,
    /// The clock fault that tripped, if any.
    pub clock_fault: Option<ClockFault>,
    /// How the pose estimate from cable lengths went.
    pub estimation: EstimationStats,
    /// The control loop at the end (weights, supervisor log).
    pub control: ControlLoop<N>,
}

/// How the pose estimate from a robot's cable lengths went over a session (all zero for a
/// robot that sends its pose).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimationStats {
    /// Measurements whose lengths gave a pose.
    pub estimated: u64,
    /// Measurements whose lengths no pose explained (the period ran without a pose). Not
    /// missing: the robot sent them.
    pub unestimated: u64,
    /// Why the last estimate failed (its residual and limit), if one did.
    pub last_error: Option<EstimateError>,
}

/// The wire mode of a supervisor state (the command's `mode` byte).
pub fn mode_code(state: SupervisorState) -> u8 {
    match state {
        SupervisorState::Ready => 0,
        SupervisorState::Running => 1,
        SupervisorState::Degraded => 2,
        SupervisorState::Holding => 3,
    }
}

/// The supervisor state a command's `mode` byte names, if any.
pub fn mode_state(code: u8) -> Option<SupervisorState> {
    [
        SupervisorState::Ready,
        SupervisorState::Running,
        SupervisorState::Degraded,
        SupervisorState::Holding,
    ]
    .into_iter()
    .find(|&s| mode_code(s) == code)
}

/// How the control thread talks to the rest of the process, without locks: records out,
/// operator commands in, and a stop flag.
pub struct Channels<'a, const N: usize> {
    /// Every period's record, for the logging thread.
    pub records: &'a mut rtrb::Producer<PeriodRecord<N>>,
    /// Operator commands (hold, resume, stop).
    pub operator: &'a mut rtrb::Consumer<Operator>,
    /// Set to end the session (Ctrl-C, or a failure on the logging side): the loop holds,
    /// ramps, sends END and returns.
    pub stop: &'a AtomicBool,
}

/// Runs a session until it ends, after [`Runtime::begin`]: one [`Runtime::period`] after
/// the other, records to the logging side (a full queue drops and counts, never blocks),
/// then [`Runtime::finish`] sends END.
pub fn run<const N: usize, L: RobotLink, C: Clock, R: Reference>(
    mut runtime: Runtime<N, L, C>,
    reference: &R,
    channels: Channels<'_, N>,
) -> Outcome<N> {
    let Channels {
        records,
        operator,
        stop,
    } = channels;
    loop {
        while let Ok(op) = operator.pop() {
            runtime.operator(op);
        }
        if stop.load(Ordering::Relaxed) {
            runtime.operator(Operator::Stop);
        }
        let (record, ended) = runtime.period(reference);
        if records.push(record).is_err() {
            runtime.count_dropped_record();
        }
        if ended {
            break;
        }
    }
    runtime.finish()
}
