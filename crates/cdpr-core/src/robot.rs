//! The planar cable-driven parallel robot: geometry, inertia, friction and tension limits
//! (paper section 2, eq. (1)).

use crate::ModelError;
use crate::math::{
    Jacobian, Lengths, Matrix3, Pose, Real, Tensions, Twist, Vector2, Vector3, Wrench, rotation,
};

/// Smallest cable length (m) and anchor separation (m) the model accepts.
pub const MIN_LENGTH: Real = 1e-9;

/// Largest anchor or attachment coordinate accepted (m). A rehabilitation CDPR spans a few
/// metres; a coordinate beyond a kilometre is a typo, and squared lengths and workspace
/// grids of such a frame would overflow.
pub const MAX_COORDINATE: Real = 1000.0;

/// Fewest cables of a robot: a planar body has 3 degrees of freedom and cables only pull,
/// so 4 is the least that can close the wrench space (paper section 2). Checked once, by
/// [`CableRobot::validate`].
pub const MIN_CABLES: usize = 4;

/// Most cables of a robot: the simulator, the robot file and the UDP protocol's per-cable
/// arrays are built for 4 to 8 (the project's one definition of the number).
pub const MAX_CABLES: usize = 8;

/// The speeds `v_s` (m/s, m/s, rad/s) over which Coulomb friction passes through zero
/// ([`CableRobot::friction_wrench`]): 1 cm/s and 0.1 rad/s, small against a gait's speeds
/// (tenths of a metre per second) and wide enough that RK4 at a 1 ms step stays stable
/// on the ramp's slope `F_s / v_s` (for the paper's 6 kg body up to `F_s` of about 160 N;
/// the robustness study goes to 6 N).
pub const COULOMB_SMOOTHING: [Real; 3] = [0.01, 0.01, 0.1];

/// Largest swivel-pulley radius accepted (m).
pub const MAX_PULLEY_RADIUS: Real = 1.0;

/// One cable: where it leaves the frame and where it is tied to the body. With the
/// `serde` feature, a `[[cables]]` table of a robot file.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Cable {
    /// Anchor `A_i` on the fixed frame, base coordinates (m): the point the cable leaves
    /// the frame from, or with a pulley the pulley's centre.
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub anchor: Vector2,
    /// Attachment `b_i` on the body, body coordinates (m).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub attachment: Vector2,
    /// Radius (m) of a pulley in the plane, centred at the anchor, that the cable leaves
    /// the frame over, signed by the way the cable runs round it on its way to the body:
    /// `> 0` counterclockwise, `< 0` clockwise (y up). 0 (default): a point anchor. The exit
    /// point moves with the cable's direction ([`pulley_cable`]).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "crate::robot::is_zero")
    )]
    pub pulley_radius: Real,
}

impl Cable {
    /// A cable from the point `anchor` to `attachment` (no pulley).
    pub const fn new(anchor: Vector2, attachment: Vector2) -> Self {
        Self {
            anchor,
            attachment,
            pulley_radius: 0.0,
        }
    }
}

/// Whether a pulley radius is zero (a robot file leaves such a key out).
#[cfg(feature = "serde")]
pub(crate) fn is_zero(v: &Real) -> bool {
    *v == 0.0
}

/// The cable over a pulley of signed radius `radius` (see [`Cable::pulley_radius`])
/// centred at `centre`, to the body point `point`: its length and the unit vector from the
/// body point toward the exit point (the direction it pulls the body), or `None` when the
/// point is on or inside the pulley.
///
/// With `d = point - centre`, `D = |d|`, `r = |radius|`, the exit point is where the
/// straight part touches the pulley, at angle `beta - sign(radius) acos(r / D)` from the
/// centre (`beta` the angle of `d`), and the length is the straight part
/// `sqrt(D^2 - r^2)` plus the arc `radius * theta`, `theta` the angle of the exit point
/// counted counterclockwise from `reference` (rad; the arc's zero). The length's gradient in
/// the body point is the straight part's direction, as for a point anchor there.
pub fn pulley_cable(
    centre: Vector2,
    point: Vector2,
    radius: Real,
    reference: Real,
) -> Option<(Real, Vector2)> {
    let d = point - centre;
    let big_d = d.norm();
    let r = radius.abs();
    if !(big_d > r + MIN_LENGTH) {
        return None;
    }
    let beta = d.y.atan2(d.x);
    let gamma = (r / big_d).acos();
    let exit_angle = beta - radius.signum() * gamma;
    let (sin, cos) = exit_angle.sin_cos();
    let exit = centre + Vector2::new(cos, sin) * r;
    let straight = point - exit;
    let length = straight.norm();
    if !(length >= MIN_LENGTH) {
        return None;
    }
    // the arc from the reference, within (-pi, pi]
    let mut theta = exit_angle - reference;
    theta -= (theta / core::f64::consts::TAU).round() * core::f64::consts::TAU;
    Some((length + radius * theta, -straight / length))
}

/// A robot with any number of cables, as a robot file describes it (with the `serde`
/// feature, key for key): the runtime-sized form of [`CableRobot`], which
/// [`RobotDescription::build`] checks and fixes to `N` cables. Every key has a default: the
/// paper's robot (docs/scenarios.md section 1).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct RobotDescription {
    /// A name for reports.
    pub name: String,
    /// Body mass `m` (kg). Default 6.
    pub mass: Real,
    /// Body moment of inertia `I` (kg m^2). Default 0.05.
    pub inertia: Real,
    /// Gravity `g` along -y (m/s^2). Default 9.81.
    pub gravity: Real,
    /// Diagonal of viscous friction `F_d` (N s/m, N s/m, N m s/rad). Default [0.5, 0.5, 0.5].
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub viscous_friction: Wrench,
    /// Coulomb friction magnitudes `F_s` (N, N, N m). Default [0, 0, 0].
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub coulomb_friction: Wrench,
    /// Lowest tension `tau_min` (N). Default 5.
    pub tension_min: Real,
    /// Highest tension `tau_max` (N). Default 400.
    pub tension_max: Real,
    /// The cables, in tension-vector order.
    pub cables: Vec<Cable>,
}

impl Default for RobotDescription {
    fn default() -> Self {
        Self::from_robot("paper", &CableRobot::paper())
    }
}

impl RobotDescription {
    /// The description of `robot`.
    pub fn from_robot<const N: usize>(name: &str, robot: &CableRobot<N>) -> Self {
        Self {
            name: name.to_string(),
            mass: robot.mass,
            inertia: robot.inertia,
            gravity: robot.gravity,
            viscous_friction: robot.viscous_friction,
            coulomb_friction: robot.coulomb_friction,
            tension_min: robot.tension_min,
            tension_max: robot.tension_max,
            cables: robot.cables.to_vec(),
        }
    }

    /// The robot with `N` cables, validated; `N` must equal `cables.len()`.
    pub fn build<const N: usize>(&self) -> Result<CableRobot<N>, ModelError> {
        let cables: [Cable; N] =
            self.cables
                .as_slice()
                .try_into()
                .map_err(|_| ModelError::CableCount {
                    described: self.cables.len(),
                    built: N,
                })?;
        let robot = CableRobot::<N> {
            cables,
            mass: self.mass,
            inertia: self.inertia,
            gravity: self.gravity,
            viscous_friction: self.viscous_friction,
            coulomb_friction: self.coulomb_friction,
            tension_min: self.tension_min,
            tension_max: self.tension_max,
        };
        robot.validate()?;
        Ok(robot)
    }
}

/// A planar CDPR with `N >= 4` cables moving one rigid body (the shank cuff) in x, y and phi.
///
/// The equations of motion are the paper's eq. (1):
/// `M q_ddot + G + F_d q_dot + F_s(q_dot) + T_d = tau_s - J^T tau`.
#[derive(Clone, Debug, PartialEq)]
pub struct CableRobot<const N: usize> {
    /// The cables, in the order of the tension vector.
    pub cables: [Cable; N],
    /// Body mass `m` (kg). Paper: 6 kg.
    pub mass: Real,
    /// Body moment of inertia `I` about its origin (kg m^2). Paper: 0.05 kg m^2.
    pub inertia: Real,
    /// Gravity acceleration `g`, acting along -y (m/s^2). Paper: 9.81 m/s^2.
    pub gravity: Real,
    /// Diagonal of the viscous friction matrix `F_d` (N s/m, N s/m, N m s/rad). Paper: 0.5 each.
    pub viscous_friction: Wrench,
    /// Coulomb friction magnitudes `F_s` (N, N, N m): `F_s(q_dot) = F_s sign(q_dot)`. Paper: 0.
    pub coulomb_friction: Wrench,
    /// Lowest admissible tension `tau_min` (N). Default 5 N keeps cables taut.
    pub tension_min: Real,
    /// Highest admissible tension `tau_max` (N). Default 400 N.
    pub tension_max: Real,
}

impl CableRobot<4> {
    /// The default robot of docs/scenarios.md section 1: a 4-cable cross configuration, 1.7 m x 1.9 m frame.
    pub fn paper() -> Self {
        let cable = |ax, ay, bx, by| Cable::new(Vector2::new(ax, ay), Vector2::new(bx, by));
        Self {
            cables: [
                cable(-0.90, 1.60, 0.12, 0.15),
                cable(0.80, 1.60, -0.12, 0.15),
                cable(-0.90, -0.30, 0.12, -0.12),
                cable(0.80, -0.30, -0.12, -0.12),
            ],
            mass: 6.0,
            inertia: 0.05,
            gravity: 9.81,
            viscous_friction: Wrench::new(0.5, 0.5, 0.5),
            coulomb_friction: Wrench::zeros(),
            tension_min: 5.0,
            tension_max: 400.0,
        }
    }
}

impl CableRobot<6> {
    /// A redundant 6-cable robot (the one of `examples/six-cable-robot.toml`): the paper's
    /// four crossed corner cables plus one cable from each side of the frame at mid height,
    /// attached at the body's sides. It keeps wrench closure along the gait after losing
    /// cable 1, 2, 5 or 6.
    pub fn six_cable_example() -> Self {
        let p = CableRobot::paper();
        let cable = |ax, ay, bx, by| Cable::new(Vector2::new(ax, ay), Vector2::new(bx, by));
        Self {
            cables: [
                p.cables[0],
                p.cables[1],
                p.cables[2],
                p.cables[3],
                cable(-0.90, 0.65, -0.12, 0.0),
                cable(0.80, 0.65, 0.12, 0.0),
            ],
            mass: p.mass,
            inertia: p.inertia,
            gravity: p.gravity,
            viscous_friction: p.viscous_friction,
            coulomb_friction: p.coulomb_friction,
            tension_min: p.tension_min,
            tension_max: p.tension_max,
        }
    }
}

/// Cable lengths, directions and the Jacobian at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics<const N: usize> {
    /// The pose these were computed at.
    pub pose: Pose,
    /// Cable lengths `l_i = |B_i - A_i|` (m); over a pulley, its straight part plus the arc
    /// ([`pulley_cable`]).
    pub lengths: Lengths<N>,
    /// The Jacobian, row `i = [s_ix, s_iy, (b_i' x s_i)_z] / l_i` (paper section 2).
    pub jacobian: Jacobian<N>,
}

impl<const N: usize> CableRobot<N> {
    /// Checks every physical parameter; the error names the first bad field.
    pub fn validate(&self) -> Result<(), ModelError> {
        if N < MIN_CABLES {
            return Err(ModelError::TooFewCables(N));
        }
        let positive = |name: &'static str, v: Real| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ModelError::Parameter {
                    name,
                    value: v,
                    expected: "a finite number > 0",
                })
            }
        };
        let non_negative = |name: &'static str, v: Real| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ModelError::Parameter {
                    name,
                    value: v,
                    expected: "a finite number >= 0",
                })
            }
        };
        positive("mass", self.mass)?;
        positive("inertia", self.inertia)?;
        non_negative("gravity", self.gravity)?;
        for k in 0..3 {
            non_negative("viscous_friction", self.viscous_friction[k])?;
            non_negative("coulomb_friction", self.coulomb_friction[k])?;
        }
        non_negative("tension_min", self.tension_min)?;
        positive("tension_max", self.tension_max)?;
        if self.tension_max <= self.tension_min {
            return Err(ModelError::Parameter {
                name: "tension_max",
                value: self.tension_max,
                expected: "greater than tension_min",
            });
        }
        for (i, c) in self.cables.iter().enumerate() {
            if !(c
                .anchor
                .iter()
                .chain(c.attachment.iter())
                .all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE))
            {
                return Err(ModelError::GeometryOutOfRange { cable: i + 1 });
            }
            if !(c.pulley_radius.abs() <= MAX_PULLEY_RADIUS) {
                return Err(ModelError::Parameter {
                    name: "pulley_radius",
                    value: c.pulley_radius,
                    expected: "a radius from -1 to 1 m (the sign is the way the cable runs round it)",
                });
            }
            for (j, d) in self.cables.iter().enumerate().skip(i + 1) {
                if (c.anchor - d.anchor).norm() < MIN_LENGTH {
                    return Err(ModelError::CoincidentAnchors {
                        first: i + 1,
                        second: j + 1,
                    });
                }
            }
        }
        Ok(())
    }

    /// The inertia matrix `M = diag(m, m, I)` (paper eq. (1)).
    #[inline]
    pub fn mass_matrix(&self) -> Matrix3 {
        Matrix3::from_diagonal(&Vector3::new(self.mass, self.mass, self.inertia))
    }

    /// The gravity term `G = [0, m g, 0]` (N) of eq. (1): the wrench gravity demands be
    /// balanced; holding the body still needs the cables to apply `+G`.
    #[inline]
    pub fn gravity_wrench(&self) -> Wrench {
        Wrench::new(0.0, self.mass * self.gravity, 0.0)
    }

    /// Friction `F_d q_dot + F_s tanh(q_dot / v_s)` (N, N, N m): eq. (1)'s
    /// `F_s sign(q_dot)` made continuous through rest over [`COULOMB_SMOOTHING`]. The
    /// simulator integrates it with RK4, which assumes a smooth right-hand side: `sign`
    /// flipped between the stages of a step near rest and made the body chatter there.
    /// Above 3 `v_s` it is within 0.5% of `sign`; the paper's `F_s` is zero, so its runs
    /// are unchanged.
    #[inline]
    pub fn friction_wrench(&self, twist: &Twist) -> Wrench {
        let smooth = Twist::from(COULOMB_SMOOTHING);
        let ramp = twist.zip_map(&smooth, |v, s| (v / s).tanh());
        self.viscous_friction.component_mul(twist) + self.coulomb_friction.component_mul(&ramp)
    }

    /// Cable attachment points `B_i = q_p + R(phi) b_i` in the base frame (m).
    pub fn attachment_points(&self, pose: &Pose) -> [Vector2; N] {
        let rot = rotation(pose.z);
        let origin = Vector2::new(pose.x, pose.y);
        core::array::from_fn(|i| origin + rot * self.cables[i].attachment)
    }

    /// Lengths and Jacobian at `pose` (paper section 2): with `s_i = B_i - A_i`,
    /// `l_i = |s_i|` and `J_i = [s_i^T, (b_i' x s_i)_z] / l_i`, `b_i' = R(phi) b_i`. Over a
    /// pulley `A_i` is the exit point and `l_i` adds the arc ([`pulley_cable`], the arc
    /// counted from the direction of the anchors' centroid).
    ///
    /// Fails when the pose is not finite (a diverged simulation or estimate) or a cable has
    /// zero length (its direction is undefined).
    /// Allocation-free; about 40 flops and one `sin_cos` per pose.
    pub fn kinematics(&self, pose: &Pose) -> Result<Kinematics<N>, ModelError> {
        if !pose.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NonFinitePose);
        }
        let rot = rotation(pose.z);
        let mut lengths = Tensions::<N>::zeros();
        let mut jacobian = Jacobian::<N>::zeros();
        for (i, cable) in self.cables.iter().enumerate() {
            let lever = rot * cable.attachment;
            if cable.pulley_radius != 0.0 {
                let point = Vector2::new(pose.x + lever.x, pose.y + lever.y);
                let (l, toward) = pulley_cable(
                    cable.anchor,
                    point,
                    cable.pulley_radius,
                    self.pulley_reference(i),
                )
                .ok_or(ModelError::ZeroLengthCable {
                    cable: i + 1,
                    pose: [pose.x, pose.y, pose.z],
                })?;
                let s = -toward;
                lengths[i] = l;
                jacobian[(i, 0)] = s.x;
                jacobian[(i, 1)] = s.y;
                jacobian[(i, 2)] = crate::math::cross_z(&lever, &s);
                continue;
            }
            let s = Vector2::new(
                pose.x + lever.x - cable.anchor.x,
                pose.y + lever.y - cable.anchor.y,
            );
            let l = s.norm();
            if !(l >= MIN_LENGTH) {
                return Err(ModelError::ZeroLengthCable {
                    cable: i + 1,
                    pose: [pose.x, pose.y, pose.z],
                });
            }
            lengths[i] = l;
            let inv = 1.0 / l;
            jacobian[(i, 0)] = s.x * inv;
            jacobian[(i, 1)] = s.y * inv;
            jacobian[(i, 2)] = crate::math::cross_z(&lever, &s) * inv;
        }
        Ok(Kinematics {
            pose: *pose,
            lengths,
            jacobian,
        })
    }

    /// Cable lengths only (m); NaN for a cable of zero length (or inside its pulley).
    pub fn cable_lengths(&self, pose: &Pose) -> Lengths<N> {
        let b = self.attachment_points(pose);
        Tensions::<N>::from_fn(|i, _| {
            let c = &self.cables[i];
            if c.pulley_radius == 0.0 {
                (b[i] - c.anchor).norm()
            } else {
                pulley_cable(c.anchor, b[i], c.pulley_radius, self.pulley_reference(i))
                    .map_or(Real::NAN, |(l, _)| l)
            }
        })
    }

    /// The zero of cable `i`'s pulley arc (rad): the direction from its anchor toward the
    /// centroid of every anchor, a direction the exit point never reaches the far side of.
    pub fn pulley_reference(&self, i: usize) -> Real {
        let centroid = self
            .cables
            .iter()
            .fold(Vector2::zeros(), |a, c| a + c.anchor)
            / N as Real;
        let d = centroid - self.cables[i].anchor;
        d.y.atan2(d.x)
    }
}

impl<const N: usize> Kinematics<N> {
    /// The wrench `-J^T tau` that tensions `tau` apply to the body (N, N, N m).
    #[inline]
    pub fn cable_wrench(&self, tensions: &Tensions<N>) -> Wrench {
        -(self.jacobian.transpose() * tensions)
    }
}
