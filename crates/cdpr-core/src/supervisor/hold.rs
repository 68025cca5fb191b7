//! The supervisor's safe hold: entering it (a trip, a lost cable), its ramp from the last
//! command, and its tensions, `tau0 = -G + K_hold (q - q_hold) + D_hold q_dot + I_hold
//! int (q - q_hold) dt` by the bounded method over the cables that have not failed; before
//! any measured pose, the weight at the declared start pose.

use super::{Supervisor, SupervisorState};
use crate::closure::CableSet;
use crate::controller::Measurement;
use crate::math::{Pose, Real, Tensions, Twist, Vector3, Wrench};
use crate::supervisor::FaultReason;
use crate::tension::{TensionMethod, distribute_excluding};

impl<const N: usize> Supervisor<N> {
    /// The tensions that carry the body's weight at the declared start pose, at rest.
    pub(super) fn weight_at_start(&mut self) -> Option<Tensions<N>> {
        let q = self.start_pose?;
        let saved = self.hold_integral;
        self.hold_integral = Vector3::zeros();
        let t = self.hold_tensions(&q, &Twist::zeros(), &q);
        self.hold_integral = saved;
        t
    }

    /// Trips on `reason` at `time` into Holding.
    pub(crate) fn trip(&mut self, time: Real, reason: FaultReason, measured: Option<&Measurement>) {
        if self.last_valid.is_none() {
            if let Some(m) = measured.filter(|m| Self::finite(m)) {
                self.hold_pose = Some(m.pose);
            }
        }
        self.enter_hold(time, SupervisorState::Holding, reason);
    }

    /// Cables `lost` went slack at `time`: Degraded when the remaining cables can hold the
    /// body at the current pose, Holding otherwise.
    pub(crate) fn lose_cables(&mut self, time: Real, lost: CableSet) {
        self.failed = self.failed.union(lost);
        let pose = self.last_valid.map(|v| v.measurement.pose);
        self.hold_pose = pose.or(self.hold_pose);
        let to = if self.begin_ramp(time) {
            SupervisorState::Degraded
        } else {
            SupervisorState::Holding
        };
        self.record(time, to, FaultReason::CableLost, lost);
    }

    pub(super) fn enter_hold(&mut self, time: Real, to: SupervisorState, reason: FaultReason) {
        if let Some(v) = &self.last_valid {
            self.hold_pose = Some(v.measurement.pose);
        }
        self.record(time, to, reason, CableSet::EMPTY);
        let _ = self.begin_ramp(time);
    }

    /// Starts the ramp from the last command to the hold; returns whether an admissible
    /// hold exists at the hold pose.
    pub(super) fn begin_ramp(&mut self, time: Real) -> bool {
        self.trip_time = time;
        self.hold_integral = Vector3::zeros();
        // the ramp starts from the last command: the law's, or Ready's hold (a trip before
        // `start`), else the lowest tensions
        let floor = Tensions::<N>::repeat(self.model.tension_min);
        self.trip_tensions = self.last_output.or(self.ready_output).unwrap_or(floor);
        self.hold_target = self.trip_tensions;
        // no pose ever measured: the weight at the declared start pose
        let hold = match self.hold_pose {
            Some(q) => self.hold_tensions(&q, &Twist::zeros(), &q),
            None => self.weight_at_start(),
        };
        if let Some(t) = hold {
            self.hold_target = t;
        }
        hold.is_some()
    }

    /// The hold command at measured pose `q`, velocity `v`, holding `target`, over the
    /// remaining cables (failed ones are sent `tau_min` and assumed to pull nothing).
    pub(super) fn hold_tensions(
        &mut self,
        q: &Pose,
        v: &Twist,
        target: &Pose,
    ) -> Option<Tensions<N>> {
        let kin = self.model.kinematics(q).ok()?;
        let c = &self.config;
        let tau0: Wrench = -self.model.gravity_wrench()
            + c.hold_stiffness.component_mul(&(q - target))
            + c.hold_damping.component_mul(v)
            + c.hold_integral.component_mul(&self.hold_integral);
        let mut t = distribute_excluding(
            &kin,
            &tau0,
            self.model.tension_min,
            self.model.tension_max,
            TensionMethod::Bounded,
            self.failed,
            Some(&mut self.hold_warm),
        )
        .ok()?
        .tensions;
        for i in self.failed.iter().filter(|&i| i < N) {
            t[i] = self.model.tension_min;
        }
        Some(t)
    }

    /// The hold output of Ready, Degraded or Holding into `out`; returns whether an
    /// admissible hold was found this period.
    pub(crate) fn hold(
        &mut self,
        time: Real,
        dt: Real,
        measurement: Option<&Measurement>,
        out: &mut Tensions<N>,
    ) -> bool {
        let m = measurement.filter(|m| Self::finite(m));
        if self.state == SupervisorState::Ready && self.hold_pose.is_none() {
            // the first finite measured pose is where Ready holds the body
            self.hold_pose = m.map(|m| m.pose);
        }
        if let (Some(m), Some(target)) = (m, self.hold_pose) {
            // integral of the hold error, clamped (anti-windup) to half the weight, 1 N m
            let limit = Vector3::new(
                0.5 * self.model.mass * self.model.gravity,
                0.5 * self.model.mass * self.model.gravity,
                1.0,
            );
            let gain = self.config.hold_integral;
            let next = self.hold_integral + (m.pose - target) * dt;
            self.hold_integral = Vector3::from_fn(|k, _| {
                if gain[k] > 0.0 {
                    next[k].clamp(-limit[k] / gain[k], limit[k] / gain[k])
                } else {
                    0.0
                }
            });
        }
        let mut feasible =
            self.hold_feasible && (self.hold_pose.is_some() || self.start_pose.is_some());
        if let (Some(m), Some(target)) = (m, self.hold_pose) {
            match self.hold_tensions(&m.pose, &m.velocity, &target) {
                Some(t) => {
                    self.hold_target = t;
                    feasible = true;
                }
                None => feasible = false,
            }
        }
        self.hold_feasible = feasible;
        if self.state == SupervisorState::Degraded && !feasible {
            // the remaining cables no longer hold the body: say so
            self.record(
                time,
                SupervisorState::Holding,
                FaultReason::TensionInfeasible,
                CableSet::EMPTY,
            );
        }
        if self.state == SupervisorState::Ready {
            *out = self.hold_target;
            self.ready_output = Some(*out);
            return feasible;
        }
        let s = ((time - self.trip_time) / self.config.hold_ramp_time).clamp(0.0, 1.0);
        *out = self.trip_tensions * (1.0 - s) + self.hold_target * s;
        // a failed cable is sent the lowest tension, ramp or no ramp, hold or none
        for i in self.failed.iter().filter(|&i| i < N) {
            out[i] = self.model.tension_min;
        }
        self.last_output = Some(*out);
        feasible
    }
}
