//! The robot's clock, watched against the PC's monotonic clock.
//!
//! Every measurement carries `robot_time_ns`, its time of validity on the robot's clock.
//! The difference `arrival - robot time` (the offset of the two clocks plus the delay on the
//! way) can grow by any delay (a busy network, a stalled sender, a stalled receiver) but it
//! can never shrink below the smallest delay. [`ClockWatch`] finds, each as a [`ClockFault`]:
//! - a **step**: a measurement that arrived more than `clock_step_bound` *before* the
//!   smallest delay allows (the robot clock jumped forward, or a forged stamp), or a robot
//!   time more than `clock_step_bound` behind the previous one (it jumped back). A late
//!   arrival is no clock fault (the watchdog and the measurement age judge lateness);
//! - a **frozen** clock: the sequence advances, the robot time does not, for more than
//!   `FROZEN_LIMIT` measurements in a row;
//! - a **period** other than the loop's: over the first [`PERIOD_SAMPLES`] sequence steps
//!   the robot's mean period differs from `dt` by more than `period_tolerance`.
//!
//! It also estimates the offset of the robot clock on the PC clock (robot time + offset =
//! PC session time of arrival, less the network delay) with a first-order filter of time
//! constant [`OFFSET_TIME_CONSTANT`]: `--clock own` maps each measurement's time of validity
//! onto the PC clock with it, so a drift of 100 ppm (0.1 ms a second) is followed instead of
//! accumulating into a watchdog trip.

use cdpr_core::math::Real;

/// Sequence steps over which the robot's period is measured.
pub const PERIOD_SAMPLES: u32 = 100;
/// Measurements in a row with the robot time standing still before it is a fault.
pub const FROZEN_LIMIT: u32 = 3;
/// Time constant of the offset filter (s): long against network jitter (tens of us),
/// short against drift (a 100 ppm drift moves the offset 0.1 ms in a second).
pub const OFFSET_TIME_CONSTANT: Real = 1.0;

/// What is wrong with the robot's clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClockFault {
    /// It stepped by this much (s) more than the PC clock between two measurements.
    Step(Real),
    /// Its time stood still while the sequence advanced.
    Frozen,
    /// It ticks at this period (s), not the loop's.
    Period(Real),
}

impl core::fmt::Display for ClockFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Step(s) => write!(
                f,
                "the robot clock stepped {:+.6} s against the PC clock",
                s
            ),
            Self::Frozen => write!(f, "the robot clock stood still while its sequence advanced"),
            Self::Period(p) => write!(
                f,
                "the robot sends every {:.6} s, not every control period",
                p
            ),
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Sample {
    sequence: u32,
    robot_ns: u64,
    arrival_ns: u64,
}

/// See the module documentation.
#[derive(Clone, Debug)]
pub struct ClockWatch {
    dt: Real,
    step_bound: Real,
    period_tolerance: Real,
    first: Option<Sample>,
    last: Option<Sample>,
    frozen: u32,
    period: Option<Real>,
    offset: Option<Real>,
    /// The smallest `arrival - robot time` seen (s), rising slowly (a robot clock slower
    /// than the PC's) with time constant [`BASELINE_TIME_CONSTANT`].
    baseline: Option<Real>,
}

/// How fast the smallest-delay baseline follows offsets above it (s).
pub const BASELINE_TIME_CONSTANT: Real = 10.0;

impl ClockWatch {
    /// A watch for a loop of period `dt` (s).
    pub fn new(dt: Real, step_bound: Real, period_tolerance: Real) -> Self {
        Self {
            dt,
            step_bound,
            period_tolerance,
            first: None,
            last: None,
            frozen: 0,
            period: None,
            offset: None,
            baseline: None,
        }
    }

    /// The robot's period measured over its first [`PERIOD_SAMPLES`] steps (s).
    pub fn period(&self) -> Option<Real> {
        self.period
    }

    /// The robot clock's offset on the PC clock (s), once estimated.
    pub fn offset(&self) -> Option<Real> {
        self.offset
    }

    /// One accepted measurement: its sequence, its robot time (ns) and when it arrived on
    /// the PC clock (ns). A fault leaves the watch's state as it was (the measurement is
    /// not believed).
    pub fn observe(
        &mut self,
        sequence: u32,
        robot_ns: u64,
        arrival_ns: u64,
    ) -> Result<(), ClockFault> {
        let now = Sample {
            sequence,
            robot_ns,
            arrival_ns,
        };
        let offset = (arrival_ns as i128 - robot_ns as i128) as Real * 1e-9;
        let Some(last) = self.last else {
            self.first = Some(now);
            self.last = Some(now);
            self.baseline = Some(offset);
            return Ok(());
        };
        let d_robot = (robot_ns as i128 - last.robot_ns as i128) as Real * 1e-9;
        let d_wall = (arrival_ns as i128 - last.arrival_ns as i128) as Real * 1e-9;
        if d_robot <= 0.0 {
            self.frozen += 1;
            if d_robot < -self.step_bound {
                return Err(ClockFault::Step(d_robot - d_wall));
            }
            if self.frozen > FROZEN_LIMIT {
                return Err(ClockFault::Frozen);
            }
            self.last = Some(Sample {
                robot_ns: last.robot_ns,
                ..now
            });
            return Ok(());
        }
        self.frozen = 0;
        let baseline = self.baseline.unwrap_or(offset);
        if offset < baseline - self.step_bound {
            // arrived before it could have: the robot clock jumped ahead
            return Err(ClockFault::Step(baseline - offset));
        }
        self.baseline = Some(if offset < baseline {
            offset
        } else {
            let alpha = 1.0 - (-d_wall.max(0.0) / BASELINE_TIME_CONSTANT).exp();
            baseline + (offset - baseline) * alpha
        });
        if self.period.is_none() {
            if let Some(first) = self.first {
                let steps = sequence.wrapping_sub(first.sequence);
                if steps >= PERIOD_SAMPLES {
                    let period = (robot_ns - first.robot_ns) as Real * 1e-9 / steps as Real;
                    self.period = Some(period);
                    if (period / self.dt - 1.0).abs() > self.period_tolerance {
                        return Err(ClockFault::Period(period));
                    }
                }
            }
        }
        self.last = Some(now);
        Ok(())
    }

    /// Updates the offset with a measurement valid at `robot_time` (s since the session's
    /// first measurement) that arrived at `arrival_time` (s on the PC session clock), and
    /// returns the time of validity on the PC session clock.
    pub fn to_pc_time(&mut self, robot_time: Real, arrival_time: Real) -> Real {
        let sample = arrival_time - robot_time;
        let offset = match self.offset {
            None => sample,
            Some(o) => {
                let alpha = 1.0 - (-self.dt / OFFSET_TIME_CONSTANT).exp();
                o + (sample - o) * alpha
            }
        };
        self.offset = Some(offset);
        robot_time + offset
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sender or receiver stalled for 30 ms, then a burst of the datagrams that waited:
    /// late, not a clock fault (the symmetric "advances differ" rule of a first draft
    /// tripped here on a loaded test machine). A forward jump of the same 30 ms is one.
    #[test]
    fn a_stall_and_burst_is_no_clock_fault_but_a_forward_jump_is() {
        let ms = 1_000_000u64;
        let mut w = ClockWatch::new(1e-3, 0.02, 0.05);
        for k in 0..200u64 {
            // datagrams 100..130 wait and arrive together at 130 ms (+0.05 ms each)
            let arrival = if (100..130).contains(&k) {
                130 * ms + (k - 100) * 50_000
            } else {
                k * ms
            };
            assert_eq!(w.observe(k as u32, k * ms, arrival), Ok(()), "k = {k}");
        }
        assert_eq!(w.period(), Some(1e-3));
        let jump = w.observe(200, 200 * ms + 30 * ms, 200 * ms);
        assert!(
            matches!(jump, Err(ClockFault::Step(s)) if (s - 0.03).abs() < 1e-6),
            "{jump:?}"
        );
    }
}
