//! `path_tunnel`, after Duschau-Wicke et al. 2010 (the Lokomat's path control): no
//! corrective force within `w` of the path (in space, timing free), a compliant wall
//! outside it, a moving window along the path and a supportive force `F_s` along it:
//! `tau0 = -s G + max(0, k (d - w) + b v_n) n [d > w] + (the same in phi) - F_s t`.
//! Settings: `[controller.path_tunnel]`; the defaults are the source's (a tunnel as wide
//! as the AAN's dead zone, no supportive force, the device's weight compensated, not the
//! limb's: `s = 0`).

use super::path::Projection;
use super::{
    Command, FreeParameter, Law, Needs, Outputs, StepInput, bad, finite, free, non_negative,
};
use crate::controller::{ConfigError, ControlError, ControllerConfig};
use crate::math::{Pose, Real, Twist, Vector2, Wrench};

const SECTION: &str = "controller.path_tunnel";

/// `[controller.path_tunnel]`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct PathTunnelSettings {
    /// Half-width `w` of the tunnel around the path (m). Default 0.05 (the dead zone's).
    pub width: Real,
    /// Half-width of the tunnel in `phi` (rad). Default 0.1.
    pub angle: Real,
    /// Wall stiffness (N/m, N m/rad). Default (1000, 10).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub stiffness: [Real; 2],
    /// Wall damping on the outward speed (N s/m, N m s/rad). Default (50, 0.5).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub damping: [Real; 2],
    /// Supportive force `F_s` along the path (N). Default 0.
    pub support: Real,
    /// Half-width of the moving window the nearest point is searched in, as a fraction of
    /// the cycle around the reference phase, in (0, 0.5]. Default 0.05.
    pub window: Real,
}

impl Default for PathTunnelSettings {
    fn default() -> Self {
        Self {
            width: 0.05,
            angle: 0.1,
            stiffness: [1000.0, 10.0],
            damping: [50.0, 0.5],
            support: 0.0,
            window: 0.05,
        }
    }
}

/// The compliant wall of the tunnel: zero within `width` of the path, outside it a spring
/// `stiffness (d - width)` plus damping `damping v_n` on the outward speed, pushing back
/// only (never pulling the body out). Returns the magnitude (>= 0) along the outward normal.
#[inline]
pub fn wall(
    distance: Real,
    outward_speed: Real,
    width: Real,
    stiffness: Real,
    damping: Real,
) -> Real {
    if distance <= width {
        0.0
    } else {
        (stiffness * (distance - width) + damping * outward_speed).max(0.0)
    }
}

/// `tau0` of the path tunnel at measured pose `q`, velocity `v`, with `proj` the nearest
/// path point (before the weight support is added).
#[inline]
pub fn tunnel_command(c: &PathTunnelSettings, q: &Pose, v: &Twist, proj: &Projection) -> Wrench {
    let n = Vector2::new(q.x - proj.point.x, q.y - proj.point.y);
    let d = n.norm();
    let mut tau0 = Wrench::zeros();
    if d > 0.0 {
        let unit = n / d;
        let speed = unit.dot(&Vector2::new(v.x, v.y));
        let f = wall(d, speed, c.width, c.stiffness[0], c.damping[0]);
        // the cables apply -tau0: tau0 along the outward normal pulls the body back in
        tau0.x += f * unit.x;
        tau0.y += f * unit.y;
    }
    let e_phi = q.z - proj.point.z;
    let sign = e_phi.signum();
    let f_phi = wall(
        e_phi.abs(),
        v.z * sign,
        c.angle,
        c.stiffness[1],
        c.damping[1],
    );
    tau0.z += f_phi * sign;
    // the supportive force along the path, in the direction of travel
    tau0.x -= c.support * proj.tangent.x;
    tau0.y -= c.support * proj.tangent.y;
    tau0
}

/// Checks a moving window's fraction of the cycle.
pub(crate) fn check_window(section: &'static str, window: Real) -> Result<(), ConfigError> {
    if window.is_finite() && window > 0.0 && window <= 0.5 {
        Ok(())
    } else {
        Err(bad(
            section,
            "window",
            window,
            "a fraction of the cycle in (0, 0.5]",
        ))
    }
}

/// The nearest path point to the measured position, searched within `window` of a cycle
/// around the phase of `q_d`.
pub(crate) fn nearest(
    x: &StepInput<'_>,
    law: &'static str,
    window: Real,
) -> Result<Projection, ControlError> {
    let path = x.path(law)?;
    let q = &x.measured.pose;
    let i = path.nearest(&x.desired.pose);
    let window = ((window * path.len() as Real).round() as usize).max(1);
    Ok(path.project(q.x, q.y, i, window))
}

/// The tunnel (no memory).
#[derive(Clone, Debug, Default)]
pub struct PathTunnel;

impl Law for PathTunnel {
    const NAME: &'static str = "path_tunnel";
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
        free("controller.path_tunnel.width", 0.005, 0.1, true),
        free("controller.path_tunnel.support", 0.0, 20.0, false),
        free("controller.weight_support", 0.0, 1.0, false),
    ];
    const DEFAULT_SUPPORT: Real = 0.0;

    fn new(_: &ControllerConfig) -> Self {
        Self
    }

    fn validate(c: &ControllerConfig) -> Result<(), ConfigError> {
        let t = &c.path_tunnel;
        non_negative(SECTION, "width", t.width)?;
        non_negative(SECTION, "angle", t.angle)?;
        for k in 0..2 {
            non_negative(SECTION, "stiffness", t.stiffness[k])?;
            non_negative(SECTION, "damping", t.damping[k])?;
        }
        non_negative(SECTION, "support", t.support)?;
        check_window(SECTION, t.window)
    }

    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
        let t = &x.config.path_tunnel;
        let proj = nearest(x, Self::NAME, t.window)?;
        let wall = tunnel_command(t, &x.measured.pose, &x.measured.velocity, &proj);
        Ok(Command {
            tau0: finite(x.support() + wall)?,
            ..Command::default()
        })
    }
}
