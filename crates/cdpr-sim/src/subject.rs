//! Models of the person in the robot: the wrench `tau_s` their leg applies (docs/scenarios.md section 5).

use cdpr_core::controller::{DesiredState, Measurement};
use cdpr_core::math::{Real, Wrench};
use cdpr_core::robot::CableRobot;

/// The subject's contribution `tau_s` to eq. (1) (N, N, N m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Subject {
    /// Applies nothing: `tau_s = 0` (a fully passive limb).
    Passive,
    /// Resists with a fraction of the wrench the desired motion needs (sim1, "10% of the
    /// desired force applied in the opposite direction"):
    /// `tau_s(t) = -fraction (M q_d_ddot + F_d q_d_dot + G)`, a function of time only.
    Resisting {
        /// Fraction (dimensionless), default 0.1.
        fraction: Real,
    },
    /// Produces `ability` times a computed-torque wrench on the real limb state (sim2, sim3):
    /// `tau_s = ability (M (q_d_ddot - 2 zeta w_n e_dot - w_n^2 e) + F_d q_dot + G)`.
    Able {
        /// `beta` in [0, 1]: 0 is passive, 1 follows the gait alone. Default 0.9.
        ability: Real,
        /// `w_n` (rad/s). Default 10.
        natural_frequency: Real,
        /// `zeta`. Default 1 (critical damping).
        damping_ratio: Real,
    },
}

impl Subject {
    /// The subject's wrench at one measurement (held over the control period).
    #[inline]
    pub fn wrench<const N: usize>(
        &self,
        robot: &CableRobot<N>,
        desired: &DesiredState,
        measured: &Measurement,
    ) -> Wrench {
        let m = robot.mass_matrix();
        let g = robot.gravity_wrench();
        match *self {
            Subject::Passive => Wrench::zeros(),
            Subject::Resisting { fraction } => {
                -(m * desired.acceleration
                    + robot.viscous_friction.component_mul(&desired.velocity)
                    + g)
                    * fraction
            }
            Subject::Able {
                ability,
                natural_frequency: wn,
                damping_ratio: zeta,
            } => {
                let e = measured.pose - desired.pose;
                let e_dot = measured.velocity - desired.velocity;
                let a = desired.acceleration - e_dot * (2.0 * zeta * wn) - e * (wn * wn);
                (m * a + robot.viscous_friction.component_mul(&measured.velocity) + g) * ability
            }
        }
    }

    /// Short name (`passive`, `resisting`, `able`).
    pub fn name(&self) -> &'static str {
        match self {
            Subject::Passive => "passive",
            Subject::Resisting { .. } => "resisting",
            Subject::Able { .. } => "able",
        }
    }
}
