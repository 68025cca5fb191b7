//! The robot's clock, watched against the PC's monotonic clock.
//!
//! Every measurement carries `robot_time_ns`, its time of validity on the robot's clock.
//! Between two accepted measurements the robot clock must advance about as much as the PC
//! clock did between their arrivals. [`ClockWatch`] finds, each as a [`ClockFault`]:
//! - a **step**: the two advances differ by more than `clock_step_bound` (a robot clock
//!   set forward or back, or a forged stamp);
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
}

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
        let Some(last) = self.last else {
            self.first = Some(now);
            self.last = Some(now);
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
        if (d_robot - d_wall).abs() > self.step_bound {
            return Err(ClockFault::Step(d_robot - d_wall));
        }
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
