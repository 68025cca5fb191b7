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
use crate::calibration::{CalibrationReport, Fitted, OBSERVABLE_LENGTH_M, SensorSample, assemble};
use crate::calibration_checks::{
    Validation, check_samples, held_out, misfit_warnings, residual_autocorrelation,
};
use crate::calibration_model::{
    CableModel, PER_CABLE, Pulleys, drawn_params, prior_parameter, prior_weight, uncertainty,
};
use crate::robot_file::RobotFile;
use cdpr_core::math::{Pose, Real, Twist};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Matrix3, Owned};

/// Most periods of the session the geometry fit uses (evenly spread; each brings its pose).
pub const LENGTHS_ONLY_FIT_SAMPLES: usize = 20_000;

/// The prior rows' weight that holds the attachments as drawn (their deviation, in m,
/// counts a million times a length residual).
const HOLD_WEIGHT: Real = 1e6;

/// Fewest periods a session must have.
const MIN_SAMPLES: usize = 200;

/// Periods on each side of the central difference that gives an estimated pose its twist
/// (5 ms at 1 kHz: 10 um encoders then give about 1 mm/s of velocity noise).
pub const TWIST_SPAN: usize = 5;

/// The geometry fit with the poses projected out (variable projection, Golub and Pereyra):
/// the parameters are the geometry alone ([`PER_CABLE`] a cable); for each trial geometry
/// every period's pose is solved by Gauss-Newton (warm from the last solution), and the
/// Jacobian is the geometry's with each period's pose directions projected out,
/// `(I - J_q J_q^+) J_g`. Period 0's pose is known and not projected. The attachments'
/// prior rows ([`PRIOR_ATTACHMENT_M`](crate::calibration_model::PRIOR_ATTACHMENT_M)) follow the lengths.
struct Projected {
    lengths: Vec<Vec<Real>>,
    known: Pose,
    pulleys: Pulleys,
    cables: usize,
    params: DVector<Real>,
    /// The geometry as drawn (offsets 0).
    drawn: Vec<Real>,
    prior_weight: Real,
    poses: Vec<Pose>,
}

impl Projected {
    fn geometry(&self) -> CableModel<'_> {
        CableModel {
            params: self.params.as_slice(),
            pulleys: &self.pulleys,
        }
    }

    fn data_rows(&self) -> usize {
        self.lengths.len() * self.cables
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
        let data = self.data_rows();
        Some(DVector::from_fn(data + 2 * n, |row, _| {
            if row < data {
                let (k, i) = (row / n, row % n);
                g.residual_at(i, &self.poses[k], self.lengths[k][i])
            } else {
                let j = row - data;
                let k = prior_parameter(j);
                self.prior_weight * (self.params[k] - self.drawn[k])
            }
        }))
    }

    fn jacobian(&self) -> Option<DMatrix<Real>> {
        let g = self.geometry();
        let n = self.cables;
        let data = self.data_rows();
        let mut j = DMatrix::zeros(data + 2 * n, PER_CABLE * n);
        let mut jg = DMatrix::zeros(n, PER_CABLE * n);
        let mut jq = DMatrix::zeros(n, 3);
        for k in 0..self.lengths.len() {
            jg.fill(0.0);
            for i in 0..n {
                let (_, dg, dq) = g.residual(i, &self.poses[k], self.lengths[k][i]);
                for c in 0..PER_CABLE {
                    jg[(i, PER_CABLE * i + c)] = dg[c];
                }
                for c in 0..3 {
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
            j.view_mut((k * n, 0), (n, PER_CABLE * n)).copy_from(&block);
        }
        for r in 0..2 * n {
            j[(data + r, prior_parameter(r))] = self.prior_weight;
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
    let drawn_p = drawn_params(drawn);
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
        pulleys: Pulleys::of(drawn),
        cables: n,
        params: DVector::from_vec(drawn_p.clone()),
        drawn: drawn_p,
        prior_weight: 0.0,
        poses: vec![start; used.len()],
    };
    let mut guess = start;
    for (k, s) in used.iter().enumerate().skip(1) {
        guess = problem.geometry().pose(&s.lengths, guess);
        problem.poses[k] = guess;
    }
    let data = problem.data_rows();
    let rms_of = |p: &Projected| rms(&p.residuals().unwrap_or_default().rows(0, data).into_owned());
    let before = rms_of(&problem);
    // twice: the prior's weight is the residual's scale over the prior's, the residual
    // that of the fit before
    problem.prior_weight = prior_weight(before);
    let (mut problem, _) = LevenbergMarquardt::new().minimize(problem);
    problem.prior_weight = prior_weight(rms_of(&problem));
    let (mut problem, mut report) = LevenbergMarquardt::new().minimize(problem);
    // lengths alone rarely observe the attachments (the poses absorb them): when they do
    // not, they are held as drawn and the rest fitted again
    let attachment_se = |p: &Projected| {
        let data = p.residuals().unwrap_or_default().rows(0, data).into_owned();
        let dof = (data.len() as Real - (PER_CABLE * n + 3 * (used.len() - 1)) as Real).max(1.0);
        let s2 = data.norm_squared() / dof;
        let (se, _, _) = p
            .jacobian()
            .map(|j| uncertainty(&j, s2, n))
            .unwrap_or_else(|| (vec![Real::INFINITY; PER_CABLE * n], Vec::new(), false));
        (0..n)
            .flat_map(|i| [se[PER_CABLE * i + 3], se[PER_CABLE * i + 4]])
            .fold(0.0, Real::max)
    };
    let worst = attachment_se(&problem);
    let hold_attachments = !(worst <= OBSERVABLE_LENGTH_M);
    let mut held_as_drawn = vec![false; PER_CABLE * n];
    let mut notes = Vec::new();
    if hold_attachments {
        notes.push(format!(
            "the attachment points are not observable from the lengths alone (standard errors up to {:.1} mm): they are held as drawn; a session with a pose sensor fits them",
            worst * 1e3
        ));
        for i in 0..n {
            held_as_drawn[PER_CABLE * i + 3] = true;
            held_as_drawn[PER_CABLE * i + 4] = true;
        }
        let drawn = DVector::from_vec(problem.drawn.clone());
        for (k, h) in held_as_drawn.iter().enumerate() {
            if *h {
                problem.params[k] = drawn[k];
            }
        }
        problem.solve_poses();
        // a weight that no fitted residual can outweigh: the attachments stay as drawn
        problem.prior_weight = HOLD_WEIGHT;
        (problem, report) = LevenbergMarquardt::new().minimize(problem);
    }
    let residuals = problem
        .residuals()
        .unwrap_or_default()
        .rows(0, data)
        .into_owned();
    let after = rms(&residuals);
    let mut warnings = Vec::new();
    if !report.termination.was_successful() {
        warnings.push(format!(
            "the fit of the geometry with the poses projected out stopped without converging ({:?})",
            report.termination
        ));
    }
    // every period but the first brings its pose as 3 unknowns
    let unknowns = PER_CABLE * n + 3 * (used.len() - 1);
    let dof = (residuals.len() as Real - unknowns as Real).max(1.0);
    let s2 = residuals.norm_squared() / dof;
    let (standard_errors, combinations, invertible) = problem
        .jacobian()
        .map(|j| uncertainty(&j, s2, n))
        .unwrap_or_else(|| (vec![Real::INFINITY; PER_CABLE * n], Vec::new(), false));
    if !invertible {
        warnings.push(
            "the geometry is not observable from these lengths (J^T J is singular): move the body over a wider area"
                .into(),
        );
    }
    warnings.extend(notes);
    warnings.extend(combinations);
    let fitted = problem.params.clone();
    // every period's pose with the calibrated geometry, and its twist, for the mass
    let calibrated = CableModel {
        params: fitted.as_slice(),
        pulleys: &problem.pulleys,
    };
    let chain = |g: &CableModel<'_>| {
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
    let drawn_geometry = CableModel {
        params: problem.drawn.as_slice(),
        pulleys: &problem.pulleys,
    };
    let drawn_poses = chain(&drawn_geometry);
    let held: Vec<usize> = (1..samples.len())
        .filter(|&k| held_out(samples[k].t))
        .collect();
    let length_rms = |g: &CableModel<'_>, poses: &[Pose]| {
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
            held: held_as_drawn,
        },
        samples,
        &posed,
    )
}
