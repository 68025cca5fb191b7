//! The cable model a calibration fits (docs/calibration.md): per cable its anchor `A_i`
//! (the pulley's centre where the cable leaves over a pulley), its encoder's length offset
//! `o_i` and its attachment `b_i` on the body; the pulleys' radii are taken as drawn. The
//! length at pose `q` is `|A_i - q_p - R(phi) b_i| + o_i` for a point anchor, and over a
//! pulley the straight part plus the arc of [`cdpr_core::robot::pulley_cable`], the arc's
//! zero held at the drawn anchors' direction during the fit (and moved to the calibrated
//! robot's after it, [`CableModel::offset_in_robot`]).

use crate::robot_file::RobotFile;
use cdpr_core::math::{Matrix3, Pose, Real, Vector2, Vector3, rotation};
use cdpr_core::robot::pulley_cable;
use nalgebra::DMatrix;

/// A length (m) whose standard error is above this is reported as not observable.
pub const OBSERVABLE_LENGTH_M: Real = 1e-3;

/// Parameters per cable: `[A_x, A_y, o, b_x, b_y]` (m).
pub const PER_CABLE: usize = 5;

/// Gauss-Newton steps of one period's forward kinematics, and the step (m, rad) below
/// which it has converged (far below an encoder's resolution).
const FK_ITERATIONS: usize = 30;
const FK_STEP_TOLERANCE: Real = 1e-10;

/// The drawn parameters of a robot file, [`PER_CABLE`] a cable (offsets 0).
pub fn drawn_params(drawn: &RobotFile) -> Vec<Real> {
    drawn
        .cables
        .iter()
        .flat_map(|c| [c.anchor.x, c.anchor.y, 0.0, c.attachment.x, c.attachment.y])
        .collect()
}

/// The arcs' zeros of a robot's pulleys (rad), as the robot model counts them.
fn references(anchors: &[Vector2]) -> Vec<Real> {
    let n = anchors.len().max(1) as Real;
    let centroid = anchors.iter().fold(Vector2::zeros(), |a, c| a + c) / n;
    anchors
        .iter()
        .map(|a| {
            let d = centroid - a;
            d.y.atan2(d.x)
        })
        .collect()
}

/// The cables' pulleys as drawn: radii and the arcs' zeros (fixed during a fit).
#[derive(Clone, Debug)]
pub struct Pulleys {
    radii: Vec<Real>,
    zeros: Vec<Real>,
}

impl Pulleys {
    /// The pulleys of the robot as drawn.
    pub fn of(drawn: &RobotFile) -> Self {
        let anchors: Vec<Vector2> = drawn.cables.iter().map(|c| c.anchor).collect();
        Self {
            radii: drawn.cables.iter().map(|c| c.pulley_radius).collect(),
            zeros: references(&anchors),
        }
    }

    /// Whether any cable leaves over a pulley.
    pub fn any(&self) -> bool {
        self.radii.iter().any(|r| *r != 0.0)
    }
}

/// The geometry `params` ([`PER_CABLE`] a cable) over the drawn pulleys.
pub struct CableModel<'a> {
    /// The parameters.
    pub params: &'a [Real],
    /// The pulleys.
    pub pulleys: &'a Pulleys,
}

impl CableModel<'_> {
    /// The residual (model minus measured length, m) of cable `i` at pose `q` for the
    /// measured length `l`, its gradient in the cable's parameters and in the pose.
    pub fn residual(&self, i: usize, q: &Pose, l: Real) -> (Real, [Real; PER_CABLE], [Real; 3]) {
        let p = &self.params[PER_CABLE * i..PER_CABLE * (i + 1)];
        let (a, offset, b) = (Vector2::new(p[0], p[1]), p[2], Vector2::new(p[3], p[4]));
        let r = rotation(q.z);
        let lever = r * b;
        let point = q.xy() + lever;
        let radius = self.pulleys.radii[i];
        // u: unit from the body point toward where the cable leaves the frame
        let (length, u) =
            pulley_cable(a, point, radius, self.pulleys.zeros[i]).unwrap_or_else(|| {
                let d = a - point;
                let n = d.norm().max(1e-12);
                (n, d / n)
            });
        let rtu = r.transpose() * u;
        // d(R b)/d phi = R [-b_y, b_x]
        let dlever = r * Vector2::new(-b.y, b.x);
        (
            length + offset - l,
            [u.x, u.y, 1.0, -rtu.x, -rtu.y],
            [-u.x, -u.y, -u.dot(&dlever)],
        )
    }

    /// The residual alone.
    pub fn residual_at(&self, i: usize, q: &Pose, l: Real) -> Real {
        self.residual(i, q, l).0
    }

    /// The pose that explains `lengths` best, by Gauss-Newton from `guess`.
    pub fn pose(&self, lengths: &[Real], guess: Pose) -> Pose {
        let mut q = guess;
        for _ in 0..FK_ITERATIONS {
            let mut jtj = Matrix3::zeros();
            let mut jtr = Vector3::zeros();
            for (i, &l) in lengths.iter().enumerate() {
                let (r, _, g) = self.residual(i, &q, l);
                let g = Vector3::new(g[0], g[1], g[2]);
                jtj += g * g.transpose();
                jtr += g * r;
            }
            let Some(step) = jtj.try_inverse().map(|m| m * jtr) else {
                break;
            };
            q -= step;
            if step.norm() < FK_STEP_TOLERANCE {
                break;
            }
        }
        q
    }

    /// Cable `i`'s offset as the calibrated robot file counts lengths: its arc's zero
    /// follows the calibrated anchors' centroid, so the fitted offset moves by the radius
    /// times the turn of that zero.
    pub fn offset_in_robot(&self, i: usize) -> Real {
        let anchors: Vec<Vector2> = (0..self.params.len() / PER_CABLE)
            .map(|k| Vector2::new(self.params[PER_CABLE * k], self.params[PER_CABLE * k + 1]))
            .collect();
        let moved = references(&anchors)[i];
        let mut turn = moved - self.pulleys.zeros[i];
        turn -= (turn / core::f64::consts::TAU).round() * core::f64::consts::TAU;
        self.params[PER_CABLE * i + 2] + self.pulleys.radii[i] * turn
    }
}

/// The standard deviation of the prior on each attachment coordinate (m): the drawings'
/// tolerance. It decides only what the lengths do not: an attachment the excitation
/// observes is fitted to its data, one it does not stays near the drawings with a
/// standard error of about this (and is reported as not observable).
pub const PRIOR_ATTACHMENT_M: Real = 0.01;

/// The parameter that prior row `j` (0 to `2 N`) of a fit holds near its drawing: cable
/// `j / 2`'s attachment x, then y.
pub fn prior_parameter(j: usize) -> usize {
    PER_CABLE * (j / 2) + 3 + j % 2
}

/// The prior rows' weight for a fit whose length residual is `rms` (m): the residual's
/// scale over the prior's, so that an attachment the lengths observe is decided by them.
pub fn prior_weight(rms: Real) -> Real {
    rms.max(1e-9) / PRIOR_ATTACHMENT_M
}

/// The standard errors of a fit (`s^2 (J^T J)^-1` with the prior rows in `J`), and the
/// combinations of parameters it cannot separate: eigenvectors of the covariance whose
/// standard error exceeds [`OBSERVABLE_LENGTH_M`], named by their largest components.
pub fn uncertainty(
    jacobian: &DMatrix<Real>,
    s2: Real,
    cables: usize,
) -> (Vec<Real>, Vec<String>, bool) {
    let k = PER_CABLE * cables;
    let jtj = jacobian.transpose() * jacobian;
    let Some(covariance) = jtj.clone().try_inverse() else {
        return (vec![Real::INFINITY; k], Vec::new(), false);
    };
    let se = (0..k)
        .map(|i| (covariance[(i, i)].max(0.0) * s2).sqrt())
        .collect();
    let eigen = nalgebra::SymmetricEigen::new(covariance * s2);
    let mut combinations = Vec::new();
    for (e, value) in eigen.eigenvalues.iter().enumerate() {
        let sd = value.max(0.0).sqrt();
        if !(sd > OBSERVABLE_LENGTH_M) {
            continue;
        }
        let v = eigen.eigenvectors.column(e);
        let mut parts: Vec<(usize, Real)> = (0..k).map(|i| (i, v[i])).collect();
        parts.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        let named: Vec<String> = parts
            .iter()
            .take_while(|(_, c)| c.abs() >= 0.25)
            .take(4)
            .map(|(i, c)| {
                format!(
                    "{} {}{:.2}",
                    parameter_name(*i),
                    if *c < 0.0 { "-" } else { "+" },
                    c.abs()
                )
            })
            .collect();
        combinations.push(format!(
            "cannot separate {} (they change the lengths alike; together they are known to {:.2} mm only): move the body over a wider area and turn it further",
            named.join(", "),
            sd * 1e3
        ));
    }
    (se, combinations, true)
}

/// The name of parameter `k` of a fit ([`PER_CABLE`] a cable).
pub fn parameter_name(k: usize) -> String {
    let what = [
        "anchor x",
        "anchor y",
        "length offset",
        "attachment x",
        "attachment y",
    ][k % PER_CABLE];
    format!("cable {} {what}", k / PER_CABLE + 1)
}
