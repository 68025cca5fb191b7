//! `force_field`, after Banala et al. 2009 (ALEX's force-field controller): relative to the
//! point `p*` of the path nearest to the measured position (timing free, within a moving
//! window around the phase of `q_d`), a spring-damper normal to the path pulls the body
//! onto it and a constant guiding force `F_t` pushes it along the direction of travel:
//! `tau0 = -s G + (k_n d + b_n v_n) n - F_t t`, and in `phi` `k_phi e_phi + b_phi e_phi_dot`
//! around the path's `phi` at `p*`. Settings: `[controller.force_field]`.

use super::{Command, FreeParameter, Law, Needs, Outputs, StepInput, finite, free, non_negative};
use crate::controller::{ConfigError, ControlError, ControllerConfig};
use crate::math::{Real, Vector2, Wrench};

const SECTION: &str = "controller.force_field";

/// `[controller.force_field]`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct ForceFieldSettings {
    /// Normal stiffness `k_n` and the `phi` stiffness `k_phi` (N/m, N m/rad). Default (500, 5).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub stiffness: [Real; 2],
    /// Normal damping `b_n` and `b_phi` (N s/m, N m s/rad). Default (50, 0.5).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub damping: [Real; 2],
    /// The tangential guiding force `F_t` (N). Default 3.
    pub guidance: Real,
    /// Half-width of the moving window the nearest point is searched in (fraction of the
    /// cycle, in (0, 0.5]). Default 0.05.
    pub window: Real,
}

impl Default for ForceFieldSettings {
    fn default() -> Self {
        Self {
            stiffness: [500.0, 5.0],
            damping: [50.0, 0.5],
            guidance: 3.0,
            window: 0.05,
        }
    }
}

/// The force field (no memory).
#[derive(Clone, Debug, Default)]
pub struct ForceField;

impl Law for ForceField {
    const NAME: &'static str = "force_field";
    const NEEDS: Needs = Needs {
        path: true,
        gravity: true,
        network: false,
    };
    const OUTPUTS: Outputs = Outputs {
        f_hat: "zero (nothing is learned)",
        weight_norm: "zero (no memory)",
    };
    const FREE: &'static [FreeParameter] = &[
        free("controller.force_field.guidance", 0.0, 20.0, false),
        free("controller.weight_support", 0.0, 1.0, false),
    ];
    /// ALEX compensated its own weight, not the leg's.
    const DEFAULT_SUPPORT: Real = 0.0;

    fn new(_: &ControllerConfig) -> Self {
        Self
    }

    fn validate(c: &ControllerConfig) -> Result<(), ConfigError> {
        let f = &c.force_field;
        for k in 0..2 {
            non_negative(SECTION, "stiffness", f.stiffness[k])?;
            non_negative(SECTION, "damping", f.damping[k])?;
        }
        non_negative(SECTION, "guidance", f.guidance)?;
        super::path_tunnel::check_window(SECTION, f.window)
    }

    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
        let f = &x.config.force_field;
        let proj = super::path_tunnel::nearest(x, Self::NAME, f.window)?;
        let (q, v) = (&x.measured.pose, &x.measured.velocity);
        let n = Vector2::new(q.x - proj.point.x, q.y - proj.point.y);
        let d = n.norm();
        let mut field = Wrench::zeros();
        if d > 0.0 {
            let unit = n / d;
            let v_n = unit.dot(&Vector2::new(v.x, v.y));
            // the cables apply -tau0: tau0 along the outward normal pulls the body in
            let push = f.stiffness[0] * d + f.damping[0] * v_n;
            field.x = push * unit.x;
            field.y = push * unit.y;
        }
        field.z = f.stiffness[1] * (q.z - proj.point.z) + f.damping[1] * x.e_dot.z;
        field.x -= f.guidance * proj.tangent.x;
        field.y -= f.guidance * proj.tangent.y;
        Ok(Command {
            tau0: finite(x.support() + field)?,
            ..Command::default()
        })
    }
}
