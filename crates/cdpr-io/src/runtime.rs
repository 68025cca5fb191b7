//! The control thread: receive, estimate, one [`ControlLoop::step`], send, and hand a record
//! of the period to the logging side through a lock-free queue. Nothing here allocates after
//! start, writes files or formats text.
//!
//! Two clocks:
//! - [`ClockMode::Robot`] (default, the FCI/FRI pattern): the robot sends a measurement every
//!   period and the controller answers each at once. A period without a measurement within
//!   1.5 periods runs without one (the supervisor's watchdog counts them).
//! - [`ClockMode::Own`]: for robots that only accept commands, `cdpr-aan` ticks on its own
//!   absolute deadlines (`clock_nanosleep`) and uses the newest measurement that arrived.

use crate::IoError;
use crate::clock::{PeriodicClock, monotonic_ns};
use crate::link::{LinkStats, RobotLink};
use crate::protocol::{
    COMMAND_END, CommandPacket, FLAG_LENGTHS, FLAG_POSE, FLAG_TENSIONS, MAX_CABLES,
    MeasurementPacket, STATUS_END,
};
use cdpr_core::closure::CableSet;
use cdpr_core::control_loop::{ControlLoop, PeriodInput, PeriodOutput, TimedMeasurement};
use cdpr_core::controller::{ControlOutput, DesiredState, Measurement};
use cdpr_core::estimate::LengthEstimator;
use cdpr_core::math::{Pose, Real, Tensions, Twist};
use cdpr_core::supervisor::{FaultReason, SupervisorState};
use hdrhistogram::Histogram;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The desired motion, sampled by the control thread (must not allocate).
pub trait Reference {
    /// The desired state at trajectory time `t` (s).
    fn desired(&self, t: Real) -> DesiredState;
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
    /// Back to Ready, forgetting the fault.
    Reset,
    /// End the session: hold for the ramp time, then stop.
    Stop,
}

/// Settings of a session.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RuntimeConfig {
    /// Control period (s).
    pub dt: Real,
    /// Session length in robot time (s): the loop stops after it.
    pub duration: Real,
    /// Who sets the period.
    pub clock: ClockMode,
    /// How long an interrupted session keeps sending the hold (s).
    pub stop_hold_time: Real,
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
    /// The measurement (measured or estimated) the period used.
    pub measurement: Option<Measurement>,
    /// The desired state.
    pub desired: DesiredState,
    /// The controller's output (stale when `controlled` is false).
    pub control: ControlOutput,
    /// The controller ran.
    pub controlled: bool,
    /// Supervisor state after the period.
    pub state: SupervisorState,
    /// A fault that tripped in this period.
    pub tripped: Option<FaultReason>,
    /// The paper method clamped a tension.
    pub saturated: bool,
    /// The rate limit acted.
    pub rate_limited: bool,
    /// Cables left out of the allocation.
    pub failed_cables: CableSet,
    /// Tensions sent (N).
    pub tensions: Tensions<N>,
    /// Tensions the robot measured (N).
    pub measured_tensions: Option<Tensions<N>>,
    /// Tension factor of the measured pose.
    pub closure_margin: Option<Real>,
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
    /// Periods whose command left more than one period after its measurement arrived
    /// (robot clock), or that woke more than half a period late (own clock).
    pub deadline_misses: u64,
}

struct Timing {
    wake: Histogram<u64>,
    compute: Histogram<u64>,
    rtt: Histogram<u64>,
    misses: u64,
}

impl Timing {
    fn new() -> Result<Self, IoError> {
        let h = || {
            Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
                .map_err(|e| IoError::Histogram(e.to_string()))
        };
        Ok(Self {
            wake: h()?,
            compute: h()?,
            rtt: h()?,
            misses: 0,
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
            deadline_misses: self.misses,
        }
    }
}

/// How a session ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    /// It ran its duration.
    Completed,
    /// The robot went silent and the watchdog tripped.
    Watchdog,
    /// The operator (or Ctrl-C) stopped it after a hold.
    Interrupted,
    /// The robot ended the session.
    RobotEnded,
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
    /// The control loop at the end (weights, supervisor log).
    pub control: ControlLoop<N>,
}

/// The wire mode of a supervisor state.
pub fn mode_code(state: SupervisorState) -> u8 {
    match state {
        SupervisorState::Ready => 0,
        SupervisorState::Running => 1,
        SupervisorState::Degraded => 2,
        SupervisorState::Holding => 3,
    }
}

/// What a session runs: the control loop, the robot link, how the pose is sensed, the
/// runtime's settings and the robot's first measurement (from
/// [`crate::link::UdpLink::wait_for_robot`]; its robot time is the session's zero).
pub struct Session<const N: usize, L> {
    /// The very control period a simulation runs.
    pub control: ControlLoop<N>,
    /// The robot.
    pub link: L,
    /// Pose from the robot or estimated from cable lengths.
    pub sensing: Sensing<N>,
    /// Period, clock, watchdog.
    pub config: RuntimeConfig,
    /// The first measurement.
    pub first: MeasurementPacket,
}

/// How the control thread talks to the rest of the process, without locks: records out,
/// operator commands in, and a stop flag.
pub struct Channels<'a, const N: usize> {
    /// Every period's record, for the logging thread.
    pub records: &'a mut rtrb::Producer<PeriodRecord<N>>,
    /// Operator commands (hold, resume, stop).
    pub operator: &'a mut rtrb::Consumer<Operator>,
    /// Set to end the session (Ctrl-C).
    pub stop: &'a AtomicBool,
}

/// Runs a session until it ends, following `reference`.
pub fn run<const N: usize, L: RobotLink, R: Reference>(
    session: Session<N, L>,
    reference: &R,
    channels: Channels<'_, N>,
) -> Result<Outcome<N>, IoError> {
    let Session {
        mut control,
        mut link,
        mut sensing,
        config,
        first,
    } = session;
    let Channels {
        records,
        operator,
        stop,
    } = channels;
    let dt = config.dt;
    let period_ns = (dt * 1e9).round() as u64;
    let t0_ns = first.robot_time_ns;
    let mut timing = Timing::new()?;
    let mut pending = Some(first);
    let mut clock = (config.clock == ClockMode::Own)
        .then(|| PeriodicClock::new(Duration::from_nanos(period_ns)));
    let mut out = PeriodOutput::<N>::default();
    let mut periods = 0u64;
    let mut command_sequence = 0u32;
    let mut last_sequence = first.sequence;
    let mut last_arrival: Option<u64> = None;
    let mut time: Real = 0.0;
    let mut trajectory_time: Real = 0.0;
    let mut was_running = false;
    let mut stopping: Option<Real> = None;
    let mut records_dropped = 0u64;
    let ending;
    control.start(0.0);
    loop {
        // 1. the measurement of this period
        let (packet, woke_at, wake_ns) = match clock.as_mut() {
            None => {
                let p = match pending.take() {
                    Some(p) => Some(p),
                    None => link.receive(Duration::from_nanos(period_ns + period_ns / 2))?,
                };
                let now = monotonic_ns();
                let wake = match (p.is_some(), last_arrival) {
                    (true, Some(prev)) => now.saturating_sub(prev).abs_diff(period_ns),
                    _ => 0,
                };
                if p.is_some() {
                    last_arrival = Some(now);
                }
                (p, now, wake)
            }
            Some(c) => {
                let (late, _) = c.wait();
                if late > period_ns / 2 {
                    timing.misses += 1;
                }
                let p = match pending.take() {
                    Some(p) => Some(p),
                    None => link.receive_latest()?,
                };
                (p, monotonic_ns(), late)
            }
        };
        if packet.is_none() {
            link.count_missing();
        }
        let robot_time =
            |p: &MeasurementPacket| p.robot_time_ns.saturating_sub(t0_ns) as Real * 1e-9;
        let previous_time = time;
        time = match (config.clock, &packet) {
            (ClockMode::Robot, Some(p)) => robot_time(p).max(time),
            (ClockMode::Robot, None) => time + dt,
            (ClockMode::Own, _) => periods as Real * dt,
        };
        // the trajectory follows the session clock while the previous period ran the
        // controller: a period that timed out and then arrived late adds no time twice
        if was_running {
            trajectory_time += time - previous_time;
        }
        // 2. pose: measured, or estimated from cable lengths
        let mut measurement = None;
        let mut measured_tensions = None;
        let mut round_trip_ns = None;
        if let Some(p) = &packet {
            last_sequence = p.sequence;
            if p.echo_stamp_ns != 0 {
                round_trip_ns = Some(woke_at.saturating_sub(p.echo_stamp_ns));
            }
            let take = |a: &[f64; MAX_CABLES]| Tensions::<N>::from_fn(|i, _| a[i]);
            if p.flags & FLAG_TENSIONS != 0 {
                measured_tensions = Some(take(&p.tensions));
            }
            let valid_at = robot_time(p);
            if p.flags & FLAG_POSE != 0 {
                measurement = Some(TimedMeasurement::new(
                    Measurement {
                        pose: Pose::from(p.pose),
                        velocity: Twist::from(p.twist),
                    },
                    valid_at,
                ));
            } else if p.flags & FLAG_LENGTHS != 0 {
                if let Sensing::Lengths(estimator) = &mut sensing {
                    match estimator.estimate(&take(&p.lengths), &take(&p.length_rates), dt) {
                        Ok(m) => measurement = Some(TimedMeasurement::new(m, valid_at)),
                        Err(_) => {
                            control.external_fault(time, FaultReason::EstimationFailed);
                        }
                    }
                }
            }
        }
        // 3. the operator
        while let Ok(op) = operator.pop() {
            match op {
                Operator::Hold => control.request_hold(time),
                Operator::Resume => control.resume(time),
                Operator::Reset => {
                    control.reset();
                    control.start(time);
                }
                Operator::Stop => {
                    if stopping.is_none() {
                        control.request_hold(time);
                        stopping = Some(time);
                    }
                }
            }
        }
        if stopping.is_none() && stop.load(Ordering::Relaxed) {
            control.request_hold(time);
            stopping = Some(time);
        }
        // 4. one control period
        let desired = reference.desired(trajectory_time);
        let input = PeriodInput {
            time,
            dt,
            measurement,
            measured_tensions,
            desired,
        };
        let report = control.step(&input, &mut out);
        // 5. the command
        command_sequence = command_sequence.wrapping_add(1);
        let mut tensions = [0.0; MAX_CABLES];
        tensions[..N].copy_from_slice(out.tensions.as_slice());
        let command = CommandPacket {
            sequence_echo: last_sequence,
            command_sequence,
            controller_stamp_ns: monotonic_ns(),
            mode: mode_code(report.state),
            reason: control
                .supervisor()
                .and_then(|s| s.first_fault())
                .map_or(0, |(_, r)| r.code()),
            cables: N as u8,
            flags: 0,
            tensions,
        };
        link.send(&command)?;
        let compute_ns = monotonic_ns().saturating_sub(woke_at);
        if packet.is_some() {
            timing.compute.record(compute_ns.max(1)).ok();
            if config.clock == ClockMode::Robot && compute_ns > period_ns {
                timing.misses += 1;
            }
            if let Some(rtt) = round_trip_ns {
                timing.rtt.record(rtt.max(1)).ok();
            }
        }
        timing.wake.record(wake_ns.max(1)).ok();
        let record = PeriodRecord {
            time,
            trajectory_time,
            sequence: packet.map(|p| p.sequence),
            measurement: measurement.map(|m| m.measurement),
            desired,
            control: out.control,
            controlled: report.controlled,
            state: report.state,
            tripped: report.tripped,
            saturated: report.saturated,
            rate_limited: report.rate_limited,
            failed_cables: report.failed_cables,
            tensions: out.tensions,
            measured_tensions,
            closure_margin: report.closure_margin,
            wake_ns,
            compute_ns,
            round_trip_ns,
        };
        if records.push(record).is_err() {
            records_dropped += 1;
        }
        periods += 1;
        was_running = report.state.is_controlling();
        // 6. the end
        if report.tripped == Some(FaultReason::Watchdog) {
            ending = Ending::Watchdog;
            break;
        }
        if packet.is_some_and(|p| p.flags & STATUS_END != 0) {
            ending = Ending::RobotEnded;
            break;
        }
        if let Some(t) = stopping {
            let ramp = control
                .supervisor()
                .map_or(0.0, |s| s.config().hold_ramp_time)
                .max(config.stop_hold_time);
            if time - t >= ramp {
                ending = Ending::Interrupted;
                break;
            }
        }
        if time + dt > config.duration - 0.5 * dt {
            ending = Ending::Completed;
            break;
        }
    }
    // tell the robot the session is over (it keeps its last command or its own safe state)
    let mut tensions = [0.0; MAX_CABLES];
    tensions[..N].copy_from_slice(out.tensions.as_slice());
    let _ = link.send(&CommandPacket {
        sequence_echo: last_sequence,
        command_sequence: command_sequence.wrapping_add(1),
        controller_stamp_ns: monotonic_ns(),
        mode: mode_code(control.state()),
        reason: 0,
        cables: N as u8,
        flags: COMMAND_END,
        tensions,
    });
    Ok(Outcome {
        ending,
        last_time: time,
        periods,
        link: link.stats(),
        timing: timing.summary(),
        records_dropped,
        control,
    })
}
