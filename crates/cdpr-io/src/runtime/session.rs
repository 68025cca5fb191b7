//! [`Runtime`]: the session loop as a type, one [`Runtime::period`] per control period.

use super::{
    Clock, ClockFault, ClockMode, ClockWatch, Ending, EstimationStats, Operator, Outcome,
    PeriodRecord, Reference, RuntimeConfig, Sensing, Timing, mode_code,
};
use crate::IoError;
use crate::link::RobotLink;
use crate::protocol::{
    COMMAND_END, CommandPacket, FLAG_LENGTHS, FLAG_POSE, FLAG_TENSIONS, MAX_CABLES,
    MeasurementPacket, STATUS_END, STATUS_ESTOP,
};
use cdpr_core::control_loop::{
    ControlLoop, PeriodInput, PeriodOutput, PeriodReport, TimedMeasurement,
};
use cdpr_core::controller::Measurement;
use cdpr_core::math::{Pose, Real, Tensions, Twist};
use cdpr_core::supervisor::{FaultReason, SupervisorState};
use std::time::Duration;

/// Commands remembered to find the one a measurement's echo names.
const SENT_RING: usize = 32;

/// The cable count fits the wire format (checked when the code is compiled).
struct FitsWire<const N: usize>;
impl<const N: usize> FitsWire<N> {
    const OK: () = assert!(
        N >= 1 && N <= MAX_CABLES,
        "a robot of more cables than the protocol carries"
    );
}

/// Where the approach to the start of the trajectory stands.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Approach {
    /// Not begun (no finite measurement yet, or after a reset).
    Waiting,
    /// The hold target travels from `from` to the start; began at `since` (s).
    Moving { from: Pose, since: Real },
    /// The law runs.
    Done,
}

/// The session loop. See the module documentation of [`crate::runtime`].
pub struct Runtime<const N: usize, L, C> {
    control: ControlLoop<N>,
    link: L,
    clock: C,
    sensing: Sensing<N>,
    config: RuntimeConfig,
    timing: Timing,
    out: PeriodOutput<N>,
    watch: ClockWatch,
    clock_fault: Option<ClockFault>,
    t0_ns: u64,
    origin_ns: u64,
    pending: Option<MeasurementPacket>,
    next_deadline_ns: u64,
    periods: u64,
    command_sequence: u32,
    last_sequence: u32,
    last_arrival_ns: Option<u64>,
    last_robot_time: Real,
    time: Real,
    trajectory_time: Real,
    was_running: bool,
    approach: Approach,
    stopping: Option<(Real, Ending)>,
    sent: [(u64, Tensions<N>); SENT_RING],
    sent_at: usize,
    expected_echo: Option<u64>,
    records_dropped: u64,
    ended: Option<Ending>,
    external_trip: Option<FaultReason>,
    estimation: EstimationStats,
    /// Session time of the last pose measured or estimated, if any.
    last_pose_at: Option<Real>,
}

impl<const N: usize, L: RobotLink, C: Clock> Runtime<N, L, C> {
    /// A session around `control` on `link`, timed by `clock`. Allocates everything the
    /// periods use (the timing histograms among them), so [`Runtime::begin`] can follow the
    /// robot's first measurement at once.
    pub fn new(
        control: ControlLoop<N>,
        link: L,
        clock: C,
        sensing: Sensing<N>,
        config: RuntimeConfig,
    ) -> Result<Self, IoError> {
        let () = FitsWire::<N>::OK;
        let (mut control, mut sensing) = (control, sensing);
        if let Some(start) = config.start_pose {
            control.set_start_pose(start);
            if let Sensing::Lengths(estimator) = &mut sensing {
                estimator.set_guess(start);
            }
        }
        Ok(Self {
            control,
            link,
            clock,
            sensing,
            watch: ClockWatch::new(config.dt, config.clock_step_bound, config.period_tolerance),
            config,
            timing: Timing::new()?,
            out: PeriodOutput::default(),
            clock_fault: None,
            t0_ns: 0,
            origin_ns: 0,
            pending: None,
            next_deadline_ns: 0,
            periods: 0,
            command_sequence: 0,
            last_sequence: 0,
            last_arrival_ns: None,
            last_robot_time: 0.0,
            time: 0.0,
            trajectory_time: 0.0,
            was_running: false,
            approach: Approach::Waiting,
            stopping: None,
            sent: [(0, Tensions::<N>::zeros()); SENT_RING],
            sent_at: 0,
            expected_echo: None,
            records_dropped: 0,
            ended: None,
            external_trip: None,
            estimation: EstimationStats::default(),
            last_pose_at: None,
        })
    }

    /// The link, e.g. to wait for the robot's first measurement before [`Runtime::begin`].
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }

    /// The control loop.
    pub fn control(&self) -> &ControlLoop<N> {
        &self.control
    }

    /// Starts the session at the robot's first measurement (its robot time is the
    /// session's zero).
    pub fn begin(&mut self, first: MeasurementPacket) {
        let now = self.clock.now_ns();
        self.t0_ns = first.robot_time_ns;
        self.origin_ns = now;
        self.next_deadline_ns = now;
        self.pending = Some(first);
    }

    /// An operator command, applied at once (between periods).
    pub fn operator(&mut self, op: Operator) {
        let time = self.time;
        match op {
            Operator::Hold => self.control.request_hold(time),
            Operator::Resume => {
                if self.approach == Approach::Done {
                    self.control.resume(time);
                }
            }
            Operator::Reset => {
                // back to Ready: the approach to the trajectory's start begins again, and
                // the trajectory with it (the law never resumes mid-gait from q_d(0))
                self.control.reset();
                self.approach = Approach::Waiting;
                self.trajectory_time = 0.0;
            }
            Operator::Stop => self.stop(Ending::Interrupted),
        }
    }

    /// Ends the session with `ending` after the hold ramp (the first reason wins).
    fn stop(&mut self, ending: Ending) {
        if self.stopping.is_none() {
            self.control.request_hold(self.time);
            self.stopping = Some((self.time, ending));
        }
    }

    /// A fault found here (clock, link, estimation, approach): the supervisor holds, and the
    /// period's record names it.
    fn fault(&mut self, time: Real, reason: FaultReason) {
        if self.control.external_fault(time, reason) {
            self.external_trip.get_or_insert(reason);
        }
    }

    /// Counts a record the logging side could not take.
    pub fn count_dropped_record(&mut self) {
        self.records_dropped += 1;
    }

    fn robot_time(&self, p: &MeasurementPacket) -> Real {
        (p.robot_time_ns as i128 - self.t0_ns as i128) as Real * 1e-9
    }

    fn session_time(&self, ns: u64) -> Real {
        ns.saturating_sub(self.origin_ns) as Real * 1e-9
    }

    /// Waits for this period's measurement: (packet, when it was taken, wake latency).
    fn receive(&mut self) -> (Option<MeasurementPacket>, u64, u64) {
        let period_ns = (self.config.dt * 1e9).round() as u64;
        let mut wake = 0;
        let got = match self.config.clock {
            ClockMode::Robot => match self.pending.take() {
                Some(p) => Ok(Some(p)),
                None => self
                    .link
                    .receive(Duration::from_nanos(period_ns + period_ns / 2)),
            },
            ClockMode::Own => {
                self.next_deadline_ns += period_ns;
                self.clock.sleep_until(self.next_deadline_ns);
                let now = self.clock.now_ns();
                wake = now.saturating_sub(self.next_deadline_ns);
                if wake > period_ns / 2 {
                    self.timing.misses += 1;
                }
                // more than a period behind: skip the missed deadlines rather than burst
                if now > self.next_deadline_ns + period_ns {
                    self.next_deadline_ns += (now - self.next_deadline_ns) / period_ns * period_ns;
                }
                match self.pending.take() {
                    Some(p) => Ok(Some(p)),
                    None => self.link.receive_latest(),
                }
            }
        };
        let now = self.clock.now_ns();
        let packet = match got {
            Ok(p) => p,
            Err(_) => {
                // a broken socket: hold, and end after the ramp, still one period a period
                self.fault(self.time, FaultReason::LinkFailed);
                self.stop(Ending::Fault(FaultReason::LinkFailed));
                if self.config.clock == ClockMode::Robot {
                    self.clock.sleep_until(now + period_ns);
                }
                None
            }
        };
        let now = self.clock.now_ns();
        if self.config.clock == ClockMode::Robot && packet.is_some() {
            if let Some(prev) = self.last_arrival_ns {
                wake = now.saturating_sub(prev).abs_diff(period_ns);
            }
            self.last_arrival_ns = Some(now);
        }
        (packet, now, wake)
    }

    /// One control period: receive, estimate, the operator's and the robot's flags, one
    /// [`ControlLoop::step`], send. Returns its record and whether the session ended.
    pub fn period<R: Reference>(&mut self, reference: &R) -> (PeriodRecord<N>, bool) {
        let dt = self.config.dt;
        let (mut packet, woke_at, wake_ns) = self.receive();
        // the robot's clock: a step, a freeze or a foreign period trips, and the packet's
        // time is not believed
        let mut clock_ok = true;
        if let Some(p) = &packet {
            if let Err(fault) = self.watch.observe(p.sequence, p.robot_time_ns, woke_at) {
                clock_ok = false;
                if self.clock_fault.is_none() {
                    self.clock_fault = Some(fault);
                }
                self.fault(self.time, FaultReason::ClockFault);
                self.stop(Ending::Fault(FaultReason::ClockFault));
            }
        }
        if !clock_ok {
            packet = None;
        }
        if packet.is_none() {
            self.link.count_missing();
        }
        let previous_time = self.time;
        let arrival = self.session_time(woke_at);
        self.time = match (self.config.clock, &packet) {
            (ClockMode::Robot, Some(p)) => self.robot_time(p).max(self.time),
            // no measurement: the robot clock extrapolated on the PC clock, so the
            // watchdog counts wall-clock periods
            (ClockMode::Robot, None) => match self.last_arrival_ns {
                Some(at) => (self.last_robot_time + (woke_at.saturating_sub(at)) as Real * 1e-9)
                    .max(self.time + dt),
                None => self.time + dt,
            },
            (ClockMode::Own, _) => self.periods as Real * dt,
        };
        let time = self.time;
        if let Some(p) = &packet {
            self.last_robot_time = self.robot_time(p);
        }
        // the trajectory follows the session clock while the previous period ran the law
        if self.was_running {
            self.trajectory_time +=
                cdpr_core::control_loop::trajectory_step(time - previous_time, dt);
        }
        // the measurement: pose, or estimated from cable lengths; tensions and the echo
        let mut measurement = None;
        let mut measured_tensions = None;
        let mut lengths = None;
        let mut applied_tensions = None;
        let mut applied_known = None;
        let mut round_trip_ns = None;
        let mut estop = false;
        let flags = packet.map_or(0, |p| p.flags);
        if let Some(p) = &packet {
            self.last_sequence = p.sequence;
            estop = p.flags & STATUS_ESTOP != 0;
            if p.echo_stamp_ns != 0 {
                round_trip_ns = Some(woke_at.saturating_sub(p.echo_stamp_ns));
            }
            // the robot did not receive the command that answered its previous measurement
            if let Some(expected) = self.expected_echo {
                if p.echo_stamp_ns != expected {
                    self.timing.late_by_echo += 1;
                }
            }
            let take = |a: &[f64; MAX_CABLES]| Tensions::<N>::from_fn(|i, _| a[i]);
            if p.flags & FLAG_TENSIONS != 0 {
                let measured = take(&p.tensions);
                measured_tensions = Some(measured);
                // the command the robot applied, by its echo; unknown (before our first
                // command, or older than the ring): compare with what was measured, i.e.
                // no tracking check this period
                applied_known = self.applied(p.echo_stamp_ns);
                applied_tensions = Some(applied_known.unwrap_or(measured));
            }
            let robot_valid = self.robot_time(p);
            let valid_at = match self.config.clock {
                ClockMode::Robot => robot_valid,
                ClockMode::Own => self.watch.to_pc_time(robot_valid, arrival),
            };
            // the encoders' lengths are kept whenever the robot sends them (a calibration
            // reads them beside the pose sensor's pose)
            if p.flags & FLAG_LENGTHS != 0 {
                lengths = Some(take(&p.lengths));
            }
            if p.flags & FLAG_POSE != 0 {
                measurement = Some(TimedMeasurement::new(
                    Measurement {
                        pose: Pose::from(p.pose),
                        velocity: Twist::from(p.twist),
                    },
                    valid_at,
                ));
            } else if let Some(measured) = lengths {
                if let Sensing::Lengths(estimator) = &mut self.sensing {
                    match estimator.estimate(&measured, &take(&p.length_rates), dt) {
                        Ok(m) => {
                            self.estimation.estimated += 1;
                            measurement = Some(TimedMeasurement::new(m, valid_at));
                        }
                        Err(e) => {
                            self.estimation.unestimated += 1;
                            self.estimation.last_error = Some(e);
                            // before the first pose, Ready holds the weight at the declared
                            // start pose and waits (below); after it, the hold of the last
                            // pose takes over at once
                            if self.last_pose_at.is_some() {
                                self.fault(time, FaultReason::EstimationFailed);
                            }
                        }
                    }
                }
            }
        }
        if measurement.is_some() {
            self.last_pose_at = Some(time);
        }
        // no pose for longer than the watchdog although the robot sends lengths: hold at
        // the last known (or declared) pose and end, so that the robot applies its brakes
        let unestimated = packet.is_some() && lengths.is_some() && measurement.is_none();
        if unestimated && self.stopping.is_none() {
            let watchdog = self
                .control
                .supervisor()
                .map_or(5, |s| s.config().watchdog_periods) as Real;
            let since = self.last_pose_at.unwrap_or(0.0);
            if time - since > (watchdog + 0.5) * dt {
                self.fault(time, FaultReason::EstimationFailed);
                self.stop(Ending::EstimationFailed);
                if self.last_pose_at.is_none() {
                    // nothing was ever under control: no ramp to hold open loop, END now
                    // (after this period's command, the weight at the declared start pose)
                    self.ended = Some(Ending::EstimationFailed);
                }
            }
        }
        // Ready: the approach to the start of the trajectory, then the law
        self.approach_step(
            measurement.as_ref().map(|m| &m.measurement),
            reference,
            time,
        );
        let desired = reference.desired(self.trajectory_time);
        let input = PeriodInput {
            time,
            dt,
            measurement,
            measured_tensions,
            applied_tensions,
            estop,
            desired,
        };
        let report = self.control.step(&input, &mut self.out);
        // the command
        self.command_sequence = self.command_sequence.wrapping_add(1);
        let mut tensions = [0.0; MAX_CABLES];
        tensions[..N].copy_from_slice(self.out.tensions.as_slice());
        let stamp = self.clock.now_ns().max(1);
        let command = CommandPacket {
            sequence_echo: self.last_sequence,
            command_sequence: self.command_sequence,
            controller_stamp_ns: stamp,
            mode: mode_code(report.state),
            reason: self.first_trip_code(),
            cables: N as u8,
            flags: 0,
            tensions,
        };
        if self.link.send(&command).is_err() {
            self.fault(time, FaultReason::LinkFailed);
            self.stop(Ending::Fault(FaultReason::LinkFailed));
        }
        self.sent[self.sent_at] = (stamp, self.out.tensions);
        self.sent_at = (self.sent_at + 1) % SENT_RING;
        if packet.is_some() {
            self.expected_echo = Some(stamp);
        }
        let compute_ns = self.clock.now_ns().saturating_sub(woke_at);
        if packet.is_some() {
            if self.timing.first_compute_ns.is_none() {
                self.timing.first_compute_ns = Some(compute_ns);
            }
            self.timing.compute.record(compute_ns.max(1)).ok();
            let period_ns = (dt * 1e9).round() as u64;
            if self.config.clock == ClockMode::Robot && compute_ns > period_ns {
                self.timing.misses += 1;
            }
            if let Some(rtt) = round_trip_ns {
                self.timing.rtt.record(rtt.max(1)).ok();
            }
        }
        self.timing.wake.record(wake_ns.max(1)).ok();
        let record = PeriodRecord {
            time,
            trajectory_time: self.trajectory_time,
            sequence: packet.map(|p| p.sequence),
            robot_flags: flags,
            measurement: measurement.map(|m| m.measurement),
            desired,
            control: self.out.control,
            report: PeriodReport {
                tripped: self.external_trip.take().or(report.tripped),
                ..report
            },
            tensions: self.out.tensions,
            measured_tensions,
            lengths,
            applied_tensions: applied_known,
            wake_ns,
            compute_ns,
            round_trip_ns,
        };
        self.periods += 1;
        self.was_running = report.state.is_controlling();
        // the end
        if report.tripped == Some(FaultReason::Watchdog) {
            // a robot that sends lengths no pose explains is not silent
            self.stop(if unestimated {
                Ending::EstimationFailed
            } else {
                Ending::Watchdog
            });
        }
        if packet.is_some_and(|p| p.flags & STATUS_END != 0) {
            self.ended = Some(Ending::RobotEnded);
        }
        if let Some((since, ending)) = self.stopping {
            let ramp = self
                .control
                .supervisor()
                .map_or(0.0, |s| s.config().hold_ramp_time)
                .max(self.config.stop_hold_time);
            if time - since >= ramp {
                self.ended.get_or_insert(ending);
            }
        }
        if self.ended.is_none() && time + dt > self.config.duration - 0.5 * dt {
            self.ended = Some(Ending::Completed);
        }
        (record, self.ended.is_some())
    }

    /// The first trip's code, which every command carries (0 when there was none).
    fn first_trip_code(&self) -> u8 {
        self.control
            .supervisor()
            .and_then(|s| s.first_fault())
            .map_or(0, |(_, r)| r.code())
    }

    /// The command sent with controller stamp `stamp`, if still remembered.
    fn applied(&self, stamp: u64) -> Option<Tensions<N>> {
        if stamp == 0 {
            return None;
        }
        self.sent.iter().find(|(s, _)| *s == stamp).map(|(_, t)| *t)
    }

    /// Moves Ready's hold toward `start` and starts the law when the body is there.
    fn approach_step<R: Reference>(&mut self, m: Option<&Measurement>, reference: &R, time: Real) {
        if self.control.state() != SupervisorState::Ready || self.stopping.is_some() {
            return;
        }
        let start = &reference.desired(0.0).pose;
        let a = self.config.approach;
        let finite = m.filter(|m| m.pose.iter().all(|v| v.is_finite()));
        if self.approach == Approach::Done {
            // back in Ready after a reset
            self.approach = Approach::Waiting;
        }
        if self.approach == Approach::Waiting {
            let Some(m) = finite else { return };
            // the hold starts where the body is
            self.approach = Approach::Moving {
                from: m.pose,
                since: time,
            };
            self.control.set_ready_target(m.pose);
            // the start ramp blends from Ready's hold, so Ready commands it for a period
            // first; without a ramp, a body already at the start is there at once and the
            // law starts in this period, as `simulate` starts
            let ramp = self
                .control
                .supervisor()
                .map_or(0.0, |s| s.config().start_ramp_time);
            if ramp > 0.0 {
                return;
            }
        }
        match self.approach {
            Approach::Done | Approach::Waiting => {}
            Approach::Moving { from, since } => {
                let travel = (start - from).xy().norm() / a.speed;
                let turn = (start.z - from.z).abs() / a.angular_speed;
                let duration = travel.max(turn);
                let s = if duration > 0.0 {
                    ((time - since) / duration).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                self.control.set_ready_target(from + (start - from) * s);
                let arrived = s >= 1.0
                    && finite.is_some_and(|m| {
                        (m.pose - start).xy().norm() <= a.tolerance
                            && (m.pose.z - start.z).abs() <= a.angular_tolerance
                    });
                if arrived {
                    self.control.start(time);
                    self.approach = Approach::Done;
                } else if time - since > duration + a.settle_time {
                    self.fault(time, FaultReason::ApproachFailed);
                    self.stop(Ending::Fault(FaultReason::ApproachFailed));
                }
            }
        }
    }

    /// Ends the session: tells the robot (END with the last command) and returns the
    /// outcome.
    pub fn finish(self) -> Outcome<N> {
        self.finish_with_link().0
    }

    /// [`Runtime::finish`], and the link back (a test reads what was sent).
    pub fn finish_with_link(mut self) -> (Outcome<N>, L) {
        let mut tensions = [0.0; MAX_CABLES];
        tensions[..N].copy_from_slice(self.out.tensions.as_slice());
        let _ = self.link.send(&CommandPacket {
            sequence_echo: self.last_sequence,
            command_sequence: self.command_sequence.wrapping_add(1),
            controller_stamp_ns: self.clock.now_ns().max(1),
            mode: mode_code(self.control.state()),
            reason: self.first_trip_code(),
            cables: N as u8,
            flags: COMMAND_END,
            tensions,
        });
        let outcome = Outcome {
            ending: self.ended.unwrap_or(Ending::Interrupted),
            last_time: self.time,
            periods: self.periods,
            link: self.link.stats(),
            timing: self.timing.summary(),
            records_dropped: self.records_dropped,
            robot_period: self.watch.period(),
            clock_fault: self.clock_fault,
            estimation: self.estimation,
            control: self.control,
        };
        (outcome, self.link)
    }
}
