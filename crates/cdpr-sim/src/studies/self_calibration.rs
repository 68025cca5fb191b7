//! Calibration from the encoders alone (docs/calibration.md, "Lengths only"): no pose
//! sensor, one known pose.
//!
//! The poses of the session become unknowns beside the anchors and offsets: for every
//! fitted period `k` and cable `i`, `l_ik = |A_i - p_k - R(phi_k) b_i| + o_i`. Lengths
//! alone fix the geometry only up to a rigid motion of the whole frame (moving every
//! anchor and every pose together changes no length), so one pose must be known: the
//! body's pose at the first recorded period (a home fixture, or the start of the session
//! measured once). With it the anchors are placed in the frame of that pose.
//!
//! The fit is Levenberg-Marquardt (the `levenberg-marquardt` crate) on the `3 N` geometry
//! parameters with the `3 (K - 1)` poses projected out (variable projection: each trial
//! geometry solves every period's pose by Gauss-Newton), over at most
//! [`LENGTHS_ONLY_FIT_SAMPLES`] periods `K` evenly spread over the session, the poses
//! started from the forward kinematics of the robot as drawn. Then
//! every period's pose is estimated with the calibrated geometry, its twist by a central
//! difference over [`TWIST_SPAN`] periods each side, and the mass by the momentum balance
//! of [`crate::calibration`].

use crate::SimError;
use crate::calibration::{CalibrationReport, Fitted, SensorSample, assemble};
use crate::calibration_checks::{
    Validation, check_samples, held_out, misfit_warnings, residual_autocorrelation,
};
use crate::robot_file::RobotFile;
use cdpr_core::math::{Pose, Real, Twist, Vector2, rotation};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Matrix3, Owned, Vector3};

/// Most periods of the session the geometry fit uses (evenly spread; each brings its pose).
pub const LENGTHS_ONLY_FIT_SAMPLES: usize = 20_000;

/// Fewest periods a session must have.
const MIN_SAMPLES: usize = 200;

/// Periods on each side of the central difference that gives an estimated pose its twist
/// (5 ms at 1 kHz: 10 um encoders then give about 1 mm/s of velocity noise).
pub const TWIST_SPAN: usize = 5;

/// Gauss-Newton steps of one period's forward kinematics, and the step (m, rad) below
/// which it has converged (far below an encoder's resolution).
const FK_ITERATIONS: usize = 30;
const FK_STEP_TOLERANCE: Real = 1e-10;

/// The geometry as `[A_x, A_y, o]` per cable, and the attachments on the body.
pub(crate) struct Geometry<'a> {
    params: &'a [Real],
    attachments: &'a [Vector2],
}

impl<'a> Geometry<'a> {
    /// The geometry of `params` (`[A_x, A_y, o]` per cable) with these attachments.
    pub(crate) fn new(params: &'a [Real], attachments: &'a [Vector2]) -> Self {
        Self {
            params,
            attachments,
        }
    }

    /// The residual of cable `i` at pose `q` for length `l` (m).
    pub(crate) fn residual_at(&self, i: usize, q: &Pose, l: Real) -> Real {
        self.residual(i, q, l).0
    }

    /// The residual of cable `i` at pose `q` for length `l`, and its gradient in
    /// (A_x, A_y, o) and in (x, y, phi).
    fn residual(&self, i: usize, q: &Pose, l: Real) -> (Real, [Real; 3], [Real; 3]) {
        let a = Vector2::new(self.params[3 * i], self.params[3 * i + 1]);
        let r = rotation(q.z);
        let b = r * self.attachments[i];
        let d = a - q.xy() - b;
        let n = d.norm().max(1e-12);
        let u = d / n;
        // d(R b)/d phi = R [-b_y, b_x]
        let db = r * Vector2::new(-self.attachments[i].y, self.attachments[i].x);
        (
            n + self.params[3 * i + 2] - l,
            [u.x, u.y, 1.0],
            [-u.x, -u.y, -u.dot(&db)],
        )
    }

    /// The pose that explains `lengths` best, by Gauss-Newton from `guess`.
    pub(crate) fn pose(&self, lengths: &[Real], guess: Pose) -> Pose {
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
}

/// The geometry fit with the poses projected out (variable projection, Golub and Pereyra):
/// the parameters are the geometry alone; for each trial geometry every period's pose is
/// solved by Gauss-Newton (warm from the last solution), and the Jacobian is the geometry's
/// with each period's pose directions projected out, `(I - J_q J_q^+) J_g`. Period 0's
/// pose is known and not projected.
struct Projected {
    lengths: Vec<Vec<Real>>,
    known: Pose,
    attachments: Vec<Vector2>,
    cables: usize,
    params: DVector<Real>,
    /// The geometry as drawn (`[A_x, A_y, 0]` per cable).
    drawn: Vec<Real>,
    poses: Vec<Pose>,
}

impl Projected {
    fn geometry(&self) -> Geometry<'_> {
        Geometry {
            params: self.params.as_slice(),
            attachments: &self.attachments,
        }
    }

    fn solve_poses(&mut self) {
        let mut poses = std::mem::take(&mut self.poses);
        let g = self.geometry();
        for (k, q) in poses.iter_mut().enumerate().skip(1) {
            *q = g.pose(&self.lengths[k], *q);
        }
        poses[0] = self.known;
        self.poses = poses;
    }
}

impl LeastSquaresProblem<Real, Dyn, Dyn> for Projected {
    type ResidualStorage = Owned<Real, Dyn>;
    type JacobianStorage = Owned<Real, Dyn, Dyn>;
    type ParameterStorage = Owned<Real, Dyn>;

    fn set_params(&mut self, x: &DVector<Real>) {
        self.params.copy_from(x);
        self.solve_poses();
    }

    fn params(&self) -> DVector<Real> {
        self.params.clone()
    }

    fn residuals(&self) -> Option<DVector<Real>> {
        let g = self.geometry();
        let n = self.cables;
        Some(DVector::from_fn(self.lengths.len() * n, |row, _| {
            let (k, i) = (row / n, row % n);
            g.residual(i, &self.poses[k], self.lengths[k][i]).0
        }))
    }

    fn jacobian(&self) -> Option<DMatrix<Real>> {
        let g = self.geometry();
        let n = self.cables;
        let mut j = DMatrix::zeros(self.lengths.len() * n, 3 * n);
        let mut jg = DMatrix::zeros(n, 3 * n);
        let mut jq = DMatrix::zeros(n, 3);
        for k in 0..self.lengths.len() {
            jg.fill(0.0);
            for i in 0..n {
                let (_, dg, dq) = g.residual(i, &self.poses[k], self.lengths[k][i]);
                for c in 0..3 {
                    jg[(i, 3 * i + c)] = dg[c];
                    jq[(i, c)] = dq[c];
                }
            }
            let block = if k == 0 {
                jg.clone()
            } else {
                let jtj: Matrix3<Real> = (jq.transpose() * &jq).fixed_view::<3, 3>(0, 0).into();
                match jtj.try_inverse() {
                    Some(inv) => {
                        let inv = DMatrix::from_column_slice(3, 3, inv.as_slice());
                        &jg - &jq * (inv * (jq.transpose() * &jg))
                    }
                    None => jg.clone(),
                }
            };
            j.view_mut((k * n, 0), (n, 3 * n)).copy_from(&block);
        }
        Some(j)
    }
}

fn rms(v: &DVector<Real>) -> Real {
    if v.is_empty() {
        return 0.0;
    }
    (v.norm_squared() / v.len() as Real).sqrt()
}

/// Calibrates the robot as drawn `drawn` from the encoder lengths (and load cells, for the
/// mass) of `samples`, the body at `start` in the first period; any pose-sensor columns are
/// ignored. See the module documentation.
pub fn calibrate_from_lengths(
    drawn: &RobotFile,
    samples: &[SensorSample],
    start: Pose,
) -> Result<(RobotFile, CalibrationReport), SimError> {
    let n = drawn.cables.len();
    let bad = |message: String| SimError::Config {
        field: "calibrate".into(),
        message,
    };
    if !start.iter().all(|v| v.is_finite()) {
        return Err(bad("the start pose is not finite".into()));
    }
    if samples.len() < MIN_SAMPLES {
        return Err(bad(format!(
            "the session has {} periods: calibration from lengths needs at least {MIN_SAMPLES}",
            samples.len()
        )));
    }
    if let Some(s) = samples
        .iter()
        .find(|s| s.lengths.len() != n || !s.lengths.iter().all(|l| l.is_finite()))
    {
        return Err(bad(format!(
            "the period at t = {} s has no finite length for every one of the {n} cables",
            s.t
        )));
    }
    check_samples(samples, n)?;
    let attachments: Vec<Vector2> = drawn.cables.iter().map(|c| c.attachment).collect();
    let drawn_params: Vec<Real> = drawn
        .cables
        .iter()
        .flat_map(|c| [c.anchor.x, c.anchor.y, 0.0])
        .collect();
    // every fifth second is held out of the fit (the first period, whose pose is known,
    // always takes part)
    let fit: Vec<&SensorSample> = samples
        .iter()
        .enumerate()
        .filter(|(k, s)| *k == 0 || !held_out(s.t))
        .map(|(_, s)| s)
        .collect();
    let stride = fit.len().div_ceil(LENGTHS_ONLY_FIT_SAMPLES).max(1);
    let used: Vec<&SensorSample> = fit.iter().step_by(stride).copied().collect();
    // the poses to start from: the drawn robot's forward kinematics, period by period
    let mut problem = Projected {
        lengths: used.iter().map(|s| s.lengths.clone()).collect(),
        known: start,
        attachments: attachments.clone(),
        cables: n,
        params: DVector::from_vec(drawn_params.clone()),
        drawn: drawn_params,
        poses: vec![start; used.len()],
    };
    let mut guess = start;
    for (k, s) in used.iter().enumerate().skip(1) {
        guess = problem.geometry().pose(&s.lengths, guess);
        problem.poses[k] = guess;
    }
    let before = rms(&problem.residuals().unwrap_or_default());
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    let residuals = problem.residuals().unwrap_or_default();
    let after = rms(&residuals);
    let mut warnings = Vec::new();
    if !report.termination.was_successful() {
        warnings.push(format!(
            "the fit of the geometry with the poses projected out stopped without converging ({:?})",
            report.termination
        ));
    }
    // every period but the first brings its pose as 3 unknowns
    let unknowns = 3 * n + 3 * (used.len() - 1);
    let dof = (residuals.len() as Real - unknowns as Real).max(1.0);
    let s2 = residuals.norm_squared() / dof;
    let covariance = problem
        .jacobian()
        .map(|j| j.transpose() * j)
        .and_then(|jtj| jtj.try_inverse());
    if covariance.is_none() {
        warnings.push(
            "the geometry is not observable from these lengths (J^T J is singular): move the body over a wider area"
                .into(),
        );
    }
    let standard_errors: Vec<Real> = (0..3 * n)
        .map(|k| {
            covariance
                .as_ref()
                .map_or(Real::INFINITY, |c| (c[(k, k)].max(0.0) * s2).sqrt())
        })
        .collect();
    let fitted = problem.params.clone();
    // every period's pose with the calibrated geometry, and its twist, for the mass
    let calibrated = Geometry {
        params: fitted.as_slice(),
        attachments: &attachments,
    };
    let chain = |g: &Geometry<'_>| {
        let mut poses = Vec::with_capacity(samples.len());
        let mut guess = start;
        for s in samples {
            guess = g.pose(&s.lengths, guess);
            poses.push(guess);
        }
        poses
    };
    let poses = chain(&calibrated);
    // the held-out periods: the length residual at the pose each geometry estimates, and
    // that pose against a pose sensor's where the recording has one (ignored by the fit)
    let drawn_geometry = Geometry {
        params: problem.drawn.as_slice(),
        attachments: &attachments,
    };
    let drawn_poses = chain(&drawn_geometry);
    let held: Vec<usize> = (1..samples.len())
        .filter(|&k| held_out(samples[k].t))
        .collect();
    let length_rms = |g: &Geometry<'_>, poses: &[Pose]| {
        let r: Vec<Real> = held
            .iter()
            .flat_map(|&k| (0..n).map(move |i| g.residual_at(i, &poses[k], samples[k].lengths[i])))
            .collect();
        rms(&DVector::from_vec(r))
    };
    let pose_rms = |poses: &[Pose]| {
        let d: Vec<Real> = held
            .iter()
            .filter_map(|&k| samples[k].pose.map(|(q, _)| (poses[k] - q).xy().norm()))
            .collect();
        (!d.is_empty()).then(|| rms(&DVector::from_vec(d)))
    };
    let validation = Validation {
        held_out_samples: held.len(),
        held_out_length_rms_before_m: length_rms(&drawn_geometry, &drawn_poses),
        held_out_length_rms_after_m: length_rms(&calibrated, &poses),
        held_out_pose_rms_before_m: pose_rms(&drawn_poses),
        held_out_pose_rms_after_m: pose_rms(&poses),
        residual_autocorrelation: residual_autocorrelation(residuals.as_slice(), n),
    };
    warnings.extend(misfit_warnings(&validation, after));
    let posed: Vec<SensorSample> = samples
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let (lo, hi) = (
                k.saturating_sub(TWIST_SPAN),
                (k + TWIST_SPAN).min(samples.len() - 1),
            );
            let dt = samples[hi].t - samples[lo].t;
            let twist: Twist = if dt > 0.0 {
                (poses[hi] - poses[lo]) / dt
            } else {
                Twist::zeros()
            };
            SensorSample {
                pose: Some((poses[k], twist)),
                ..s.clone()
            }
        })
        .collect();
    assemble(
        drawn,
        Fitted {
            params: fitted,
            standard_errors,
            fit_samples: used.len(),
            length_rms_before_m: before,
            length_rms_after_m: after,
            solver: format!("{:?}", report.termination),
            validation,
            warnings,
        },
        samples,
        &posed,
    )
}
