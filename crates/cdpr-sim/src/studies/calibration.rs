//! Calibration of a robot from one recorded session (docs/calibration.md): what the
//! sensors reported every period (`sensors.csv`: pose sensor, encoders, load cells), and the
//! estimates of the anchors, the encoders' length offsets and the body's mass by nonlinear
//! least squares (Levenberg-Marquardt, the `levenberg-marquardt` crate).
//!
//! - Geometry: for every period with a pose and every cable `i`, the encoder's length is
//!   `l_i = |B_i(q) - A_i| + o_i` (attachment `B_i` at the measured pose, anchor `A_i`,
//!   offset `o_i`); the anchors and offsets minimise the squared length residuals. The
//!   attachments on the body are taken as drawn. The pose sensor fixes the frame; without
//!   one, [`crate::self_calibration`] fits the poses too from one known pose.
//! - Mass: over windows of [`MASS_WINDOW_S`], the change of momentum equals the impulse of
//!   the cables (load cells, at the calibrated anchors), gravity and the drawn friction:
//!   `m (v(t1) - v(t0) + g (t1 - t0) y) = int (J^T tau - F_d v - F_s) dt` in x and y, a
//!   linear least-squares problem in `m`. Nobody may push the body meanwhile: a person in
//!   the robot must stay passive, or the session is run empty.
//!
//! Standard errors are those of the linearised problem at the solution
//! (`s^2 (J^T J)^-1`, `s^2` the residual variance); a parameter whose standard error
//! exceeds [`OBSERVABLE_LENGTH_M`] (or 1 % of the mass) is reported with a warning that the
//! excitation does not make it observable.

use crate::SimError;
use crate::calibration_checks::{
    Validation, check_samples, held_out, misfit_warnings, residual_autocorrelation,
};
use crate::calibration_model::{
    CableModel, PER_CABLE, Pulleys, drawn_params, prior_parameter, prior_weight, uncertainty,
};
use crate::plant::PlantState;
use crate::robot_file::RobotFile;
use crate::run::{Resolved, build};
use crate::with_cables;
use cdpr_core::math::{Pose, Real, Tensions, Twist, Vector2};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// Length of the windows of the mass estimate (s).
pub const MASS_WINDOW_S: Real = 0.1;

pub use crate::calibration_model::OBSERVABLE_LENGTH_M;

/// Most periods used by the geometry fit (evenly spaced over the session).
pub const MAX_FIT_SAMPLES: usize = 20_000;

/// What the sensors reported in one control period.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorSample {
    /// Time (s).
    pub t: Real,
    /// The pose sensor's pose and twist, if it reported.
    pub pose: Option<(Pose, Twist)>,
    /// Encoder lengths (m).
    pub lengths: Vec<Real>,
    /// Load-cell tensions (N) of the previous period, if any.
    pub tensions: Option<Vec<Real>>,
}

/// The header of `sensors.csv` for `cables` cables.
pub fn csv_header(cables: usize) -> String {
    let mut h = String::from("t,x,y,phi,vx,vy,omega");
    for i in 1..=cables {
        let _ = write!(h, ",l{i}");
    }
    for i in 1..=cables {
        let _ = write!(h, ",tau{i}");
    }
    h
}

/// One row of `sensors.csv` (no newline); a missing reading is an empty field.
pub fn csv_row(s: &SensorSample, cables: usize) -> String {
    let mut r = format!("{}", s.t);
    match &s.pose {
        Some((p, v)) => {
            for x in p.iter().chain(v.iter()) {
                let _ = write!(r, ",{x}");
            }
        }
        None => r.push_str(",,,,,,"),
    }
    for l in &s.lengths {
        let _ = write!(r, ",{l}");
    }
    match &s.tensions {
        Some(t) => {
            for x in t {
                let _ = write!(r, ",{x}");
            }
        }
        None => r.push_str(&",".repeat(cables)),
    }
    r
}

/// Reads `sensors.csv` text (`source` names it in errors): the number of cables and the
/// samples.
pub fn parse_csv(text: &str, source: &str) -> Result<(usize, Vec<SensorSample>), SimError> {
    let fail = |line: usize, message: String| SimError::File {
        path: source.to_string(),
        message: format!("line {line}: {message}"),
    };
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().trim();
    let columns = header.split(',').count();
    let cables = columns.saturating_sub(7) / 2;
    if !(4..=crate::robot_file::MAX_CABLES).contains(&cables) || header != csv_header(cables) {
        return Err(fail(
            1,
            "expected the header of a sensors.csv, `t,x,y,phi,vx,vy,omega,l1,..,lN,tau1,..,tauN` with 4 to 8 cables".into(),
        ));
    }
    let mut samples = Vec::new();
    for (k, line) in lines.enumerate() {
        let n = k + 2;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != columns {
            return Err(fail(
                n,
                format!("{} fields, expected {columns}", fields.len()),
            ));
        }
        let num = |i: usize| -> Result<Option<Real>, SimError> {
            let f = fields[i];
            if f.is_empty() {
                return Ok(None);
            }
            match f.parse::<Real>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(fail(n, format!("column {} is not a finite number", i + 1))),
            }
        };
        let Some(t) = num(0)? else {
            return Err(fail(n, "the time is missing".into()));
        };
        let pose: Vec<Option<Real>> = (1..7).map(num).collect::<Result<_, _>>()?;
        let pose = pose
            .iter()
            .copied()
            .collect::<Option<Vec<Real>>>()
            .map(|p| (Pose::new(p[0], p[1], p[2]), Twist::new(p[3], p[4], p[5])));
        let lengths: Option<Vec<Real>> = (7..7 + cables)
            .map(num)
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .collect();
        let Some(lengths) = lengths else {
            return Err(fail(n, "a cable length is missing".into()));
        };
        let tensions: Option<Vec<Real>> = (7 + cables..columns)
            .map(num)
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .collect();
        samples.push(SensorSample {
            t,
            pose,
            lengths,
            tensions,
        });
    }
    Ok((cables, samples))
}

/// Runs a loaded scenario for `cycles` (its own when `None`) as `simulate` does and returns
/// what the sensors reported every period (`sensors.csv`). No I/O.
pub fn record(resolved: &Resolved, cycles: Option<u32>) -> Result<Vec<SensorSample>, SimError> {
    with_cables!(resolved.robot.cables.len(), N => {
        let nominal = resolved.robot.build::<N>()?;
        let mut sim = build::<N>(resolved, &nominal)?;
        let cycles = cycles.unwrap_or(resolved.scenario.cycles);
        let dt = resolved.scenario.simulation.dt;
        let total = (cycles as Real * sim.trajectory_period() / dt).round() as u64;
        let mut out = Vec::with_capacity(total.min(10_000_000) as usize);
        for _ in 0..total {
            let (lengths, _) = sim.robot().lengths()?;
            let tensions = sim.robot().load_cells();
            let t = sim.time();
            sim.step()?;
            out.push(SensorSample {
                t,
                pose: sim
                    .last_measurement()
                    .map(|m| (m.measurement.pose, m.measurement.velocity)),
                lengths: lengths.as_slice().to_vec(),
                tensions: tensions.map(|t| t.as_slice().to_vec()),
            });
        }
        Ok(out)
    })
}

/// One estimated parameter.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Estimate {
    /// What it is (`cable 1 anchor x`, `cable 1 length offset`, `mass`).
    pub name: String,
    /// Unit (`m`, `kg`).
    pub unit: String,
    /// The value on the drawings (0 for an offset).
    pub drawn: Real,
    /// The estimate.
    pub estimate: Real,
    /// Its standard error (0 when held as drawn).
    pub standard_error: Real,
    /// Held at its drawn value, not fitted: the recording cannot observe it (the
    /// attachments from lengths alone).
    #[serde(default)]
    pub held_as_drawn: bool,
}

/// What `calibrate` found.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CalibrationReport {
    /// Periods in the session.
    pub samples: usize,
    /// Periods used by the geometry fit.
    pub fit_samples: usize,
    /// Windows used by the mass estimate.
    pub mass_windows: usize,
    /// Every estimate: per cable its anchor (x, y) and length offset, then the mass.
    pub estimates: Vec<Estimate>,
    /// RMS length residual with the drawn anchors and no offsets (m).
    pub length_rms_before_m: Real,
    /// RMS length residual at the estimates (m).
    pub length_rms_after_m: Real,
    /// RMS momentum residual of the mass windows with the drawn mass (N s).
    pub impulse_rms_before_ns: Real,
    /// The same at the estimated mass and anchors (N s).
    pub impulse_rms_after_ns: Real,
    /// Why the solver stopped.
    pub solver: String,
    /// The periods held out of the fit and what the residuals say
    /// ([`crate::calibration_checks`]).
    #[serde(default)]
    pub validation: Validation,
    /// Parameters the excitation does not make observable, structural misfits, and other
    /// doubts.
    pub warnings: Vec<String>,
}

impl CalibrationReport {
    /// The estimate called `name`.
    pub fn get(&self, name: &str) -> Option<&Estimate> {
        self.estimates.iter().find(|e| e.name == name)
    }
}

/// The length residuals of the geometry fit over its periods (parameters
/// [`PER_CABLE`] a cable), then the attachments' prior rows ([`PRIOR_ATTACHMENT_M`](crate::calibration_model::PRIOR_ATTACHMENT_M)).
struct Geometry {
    /// Per period: the pose sensor's pose and the encoders' lengths.
    periods: Vec<(Pose, Vec<Real>)>,
    pulleys: Pulleys,
    cables: usize,
    /// The drawn parameters (the prior's centre).
    drawn: Vec<Real>,
    /// The prior rows' weight: the residual's scale over the prior's.
    prior_weight: Real,
    params: DVector<Real>,
}

impl Geometry {
    fn model(&self) -> CableModel<'_> {
        CableModel {
            params: self.params.as_slice(),
            pulleys: &self.pulleys,
        }
    }

    fn data_rows(&self) -> usize {
        self.periods.len() * self.cables
    }
}

impl LeastSquaresProblem<Real, Dyn, Dyn> for Geometry {
    type ResidualStorage = Owned<Real, Dyn>;
    type JacobianStorage = Owned<Real, Dyn, Dyn>;
    type ParameterStorage = Owned<Real, Dyn>;

    fn set_params(&mut self, x: &DVector<Real>) {
        self.params.copy_from(x);
    }

    fn params(&self) -> DVector<Real> {
        self.params.clone()
    }

    fn residuals(&self) -> Option<DVector<Real>> {
        let m = self.model();
        let n = self.cables;
        let data = self.data_rows();
        Some(DVector::from_fn(data + 2 * n, |row, _| {
            if row < data {
                let (k, i) = (row / n, row % n);
                let (q, l) = &self.periods[k];
                m.residual_at(i, q, l[i])
            } else {
                let j = row - data;
                let k = prior_parameter(j);
                self.prior_weight * (self.params[k] - self.drawn[k])
            }
        }))
    }

    fn jacobian(&self) -> Option<DMatrix<Real>> {
        let m = self.model();
        let n = self.cables;
        let data = self.data_rows();
        let mut j = DMatrix::zeros(data + 2 * n, PER_CABLE * n);
        for row in 0..data {
            let (k, i) = (row / n, row % n);
            let (q, l) = &self.periods[k];
            let (_, g, _) = m.residual(i, q, l[i]);
            for c in 0..PER_CABLE {
                j[(row, PER_CABLE * i + c)] = g[c];
            }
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

/// Estimates the anchors, the encoders' length offsets and the mass of the robot as built
/// from `samples` of a session with the robot as drawn `drawn`: the calibrated robot file
/// (the drawn one with the estimated anchors and mass) and the report.
pub fn calibrate(
    drawn: &RobotFile,
    samples: &[SensorSample],
) -> Result<(RobotFile, CalibrationReport), SimError> {
    let n = drawn.cables.len();
    let bad = |message: String| SimError::Config {
        field: "calibrate".into(),
        message,
    };
    if let Some(s) = samples.iter().find(|s| s.lengths.len() != n) {
        return Err(bad(format!(
            "the session has {} cables and the robot as drawn {n}",
            s.lengths.len()
        )));
    }
    check_samples(samples, n)?;
    // every fifth second is held out of the fit, to check it on what it did not see
    let all_posed: Vec<&SensorSample> = samples.iter().filter(|s| s.pose.is_some()).collect();
    let (held, posed): (Vec<&SensorSample>, Vec<&SensorSample>) =
        all_posed.iter().partition(|s| held_out(s.t));
    if posed.len() < 10 * n {
        return Err(bad(format!(
            "the session has {} periods with a pose; calibration needs a pose sensor during the session and at least {} periods, or the lengths alone with a known start pose (calibrate --start-pose)",
            posed.len(),
            10 * n
        )));
    }
    // the geometry fit, on at most MAX_FIT_SAMPLES evenly spaced periods
    let stride = posed.len().div_ceil(MAX_FIT_SAMPLES).max(1);
    let used: Vec<&SensorSample> = posed.iter().step_by(stride).copied().collect();
    let periods: Vec<(Pose, Vec<Real>)> = used
        .iter()
        .map(|s| (s.pose.unwrap_or_default().0, s.lengths.clone()))
        .collect();
    let drawn_p = drawn_params(drawn);
    let start = DVector::from_vec(drawn_p.clone());
    let mut problem = Geometry {
        periods,
        pulleys: Pulleys::of(drawn),
        cables: n,
        drawn: drawn_p,
        prior_weight: 0.0,
        params: start.clone(),
    };
    let data = problem.data_rows();
    let rms_of = |p: &Geometry| rms(&p.residuals().unwrap_or_default().rows(0, data).into_owned());
    let before = rms_of(&problem);
    // twice: the prior's weight is the residual's scale over the prior's, the residual
    // that of the fit before
    problem.prior_weight = prior_weight(before);
    let (mut problem, _) = LevenbergMarquardt::new().minimize(problem);
    problem.prior_weight = prior_weight(rms_of(&problem));
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    let fitted = problem.params();
    let all = problem.residuals().unwrap_or_default();
    let residuals = all.rows(0, data).into_owned();
    let after = rms(&residuals);
    let mut warnings = Vec::new();
    if !report.termination.was_successful() {
        warnings.push(format!(
            "the geometry fit stopped without converging ({:?})",
            report.termination
        ));
    }
    let dof = (residuals.len() as Real - (PER_CABLE * n) as Real).max(1.0);
    let s2 = residuals.norm_squared() / dof;
    let (standard_errors, combinations, invertible) = problem
        .jacobian()
        .map(|j| uncertainty(&j, s2, n))
        .unwrap_or_else(|| (vec![Real::INFINITY; PER_CABLE * n], Vec::new(), false));
    if !invertible {
        warnings.push(
            "the geometry is not observable from this excitation (J^T J is singular): move the body over a wider area"
                .into(),
        );
    }
    warnings.extend(combinations);
    // the held-out periods: their length residuals, and the pose the geometry estimates
    // from their lengths against the pose sensor's, drawn and calibrated
    let validation = Validation {
        held_out_samples: held.len(),
        held_out_length_rms_before_m: held_out_rms(&held, &problem.pulleys, &start),
        held_out_length_rms_after_m: held_out_rms(&held, &problem.pulleys, &fitted),
        held_out_pose_rms_before_m: held_out_pose_rms(&held, &problem.pulleys, &start),
        held_out_pose_rms_after_m: held_out_pose_rms(&held, &problem.pulleys, &fitted),
        residual_autocorrelation: residual_autocorrelation(residuals.as_slice(), n),
    };
    warnings.extend(misfit_warnings(&validation, after));
    let geometry = Fitted {
        params: fitted,
        standard_errors,
        fit_samples: used.len(),
        length_rms_before_m: before,
        length_rms_after_m: after,
        solver: format!("{:?}", report.termination),
        validation,
        warnings,
        held: vec![false; PER_CABLE * n],
    };
    assemble(drawn, geometry, samples, samples)
}

/// A geometry fit: per cable `[A_x, A_y, o]` and their standard errors, with its residuals.
pub(crate) struct Fitted {
    pub(crate) params: DVector<Real>,
    pub(crate) standard_errors: Vec<Real>,
    pub(crate) fit_samples: usize,
    pub(crate) length_rms_before_m: Real,
    pub(crate) length_rms_after_m: Real,
    pub(crate) solver: String,
    pub(crate) validation: Validation,
    pub(crate) warnings: Vec<String>,
    /// Per parameter: held at its drawn value, not fitted.
    pub(crate) held: Vec<bool>,
}

/// RMS length residual of `samples` (with poses) under the geometry `params`.
fn held_out_rms(samples: &[&SensorSample], pulleys: &Pulleys, params: &DVector<Real>) -> Real {
    let g = CableModel {
        params: params.as_slice(),
        pulleys,
    };
    let r: Vec<Real> = samples
        .iter()
        .filter_map(|s| s.pose.map(|(q, _)| (q, s)))
        .flat_map(|(q, s)| {
            let g = &g;
            s.lengths
                .iter()
                .enumerate()
                .map(move |(i, &l)| g.residual_at(i, &q, l))
        })
        .collect();
    rms(&DVector::from_vec(r))
}

/// RMS distance (m) between the pose the geometry `params` estimates from the lengths of
/// `samples` (started at the sensor's pose) and the sensor's pose; `None` without samples.
fn held_out_pose_rms(
    samples: &[&SensorSample],
    pulleys: &Pulleys,
    params: &DVector<Real>,
) -> Option<Real> {
    let g = CableModel {
        params: params.as_slice(),
        pulleys,
    };
    let d: Vec<Real> = samples
        .iter()
        .filter_map(|s| s.pose.map(|(q, _)| (q, s)))
        .map(|(q, s)| (g.pose(&s.lengths, q) - q).xy().norm())
        .collect();
    (!d.is_empty()).then(|| rms(&DVector::from_vec(d)))
}

/// The calibrated robot and the report from a geometry fit, the mass estimated from
/// `posed` (samples with poses and twists: measured, or estimated from the lengths);
/// `samples` is the session as recorded.
pub(crate) fn assemble(
    drawn: &RobotFile,
    geometry: Fitted,
    samples: &[SensorSample],
    posed: &[SensorSample],
) -> Result<(RobotFile, CalibrationReport), SimError> {
    let n = drawn.cables.len();
    let Fitted {
        params: fitted,
        standard_errors,
        fit_samples,
        length_rms_before_m: before,
        length_rms_after_m: after,
        solver,
        validation,
        mut warnings,
        held,
    } = geometry;
    let se = |k: usize| standard_errors[k];
    let drawn_p = drawn_params(drawn);
    let pulleys = Pulleys::of(drawn);
    let model = CableModel {
        params: fitted.as_slice(),
        pulleys: &pulleys,
    };
    let mut estimates = Vec::new();
    let mut robot = drawn.clone();
    for i in 0..n {
        for (c, what) in [
            (0, "anchor x"),
            (1, "anchor y"),
            (2, "length offset"),
            (3, "attachment x"),
            (4, "attachment y"),
        ] {
            let k = PER_CABLE * i + c;
            estimates.push(Estimate {
                name: format!("cable {} {what}", i + 1),
                unit: "m".into(),
                drawn: drawn_p[k],
                // the offset as the calibrated robot file counts a pulley's arc
                estimate: if c == 2 {
                    model.offset_in_robot(i)
                } else {
                    fitted[k]
                },
                standard_error: if held[k] { 0.0 } else { se(k) },
                held_as_drawn: held[k],
            });
        }
        robot.cables[i].anchor = Vector2::new(fitted[PER_CABLE * i], fitted[PER_CABLE * i + 1]);
        robot.cables[i].attachment =
            Vector2::new(fitted[PER_CABLE * i + 3], fitted[PER_CABLE * i + 4]);
    }
    let moved: Vec<(Real, Real)> = drawn
        .cables
        .iter()
        .zip(&robot.cables)
        .map(|(d, c)| {
            (
                (c.anchor - d.anchor).norm(),
                (c.attachment - d.attachment).norm(),
            )
        })
        .collect();
    warnings.extend(crate::calibration_checks::implausible_changes(&moved));
    for e in estimates.iter().filter(|e| !e.held_as_drawn) {
        if !(e.standard_error <= OBSERVABLE_LENGTH_M) {
            warnings.push(format!(
                "{} is not observable from this excitation (standard error {:.2} mm): move the body over a wider area",
                e.name,
                e.standard_error * 1e3
            ));
        }
    }
    let mass = with_cables!(n, N => mass_estimate::<N>(&robot, drawn.mass, posed))?;
    if mass.windows < 10 {
        warnings.push(format!(
            "the mass is estimated from {} windows of {MASS_WINDOW_S} s with load-cell readings and poses; at least 10 are needed",
            mass.windows
        ));
    }
    if !(mass.standard_error <= 0.01 * mass.estimate.abs()) {
        warnings.push(format!(
            "the mass is not observable from this session (standard error {:.3} kg)",
            mass.standard_error
        ));
    }
    estimates.push(Estimate {
        name: "mass".into(),
        unit: "kg".into(),
        drawn: drawn.mass,
        estimate: mass.estimate,
        standard_error: mass.standard_error,
        held_as_drawn: false,
    });
    if mass.estimate.is_finite() && mass.estimate > 0.0 {
        robot.mass = mass.estimate;
    }
    robot.name = format!("{} (calibrated)", drawn.name);
    Ok((
        robot,
        CalibrationReport {
            samples: samples.len(),
            fit_samples,
            mass_windows: mass.windows,
            estimates,
            length_rms_before_m: before,
            length_rms_after_m: after,
            impulse_rms_before_ns: mass.rms_before,
            impulse_rms_after_ns: mass.rms_after,
            solver,
            validation,
            warnings,
        },
    ))
}

struct Mass {
    estimate: Real,
    standard_error: Real,
    windows: usize,
    rms_before: Real,
    rms_after: Real,
}

/// The mass from the momentum balance over windows (see the module's documentation).
fn mass_estimate<const N: usize>(
    file: &RobotFile,
    drawn_mass: Real,
    samples: &[SensorSample],
) -> Result<Mass, SimError> {
    let robot = file.build::<N>()?;
    let dt_of = |k: usize| samples[k + 1].t - samples[k].t;
    // (d, w) per window: d = dv + g T y, w = the cables' and friction's impulse
    let mut rows: Vec<(Vector2, Vector2)> = Vec::new();
    let mut k = 0;
    while k + 1 < samples.len() {
        let t0 = samples[k].t;
        let mut impulse = Vector2::zeros();
        let mut j = k;
        let mut whole = true;
        while j + 1 < samples.len() && samples[j].t - t0 < MASS_WINDOW_S - 1e-9 {
            // the tensions applied over period j are read by the load cells at j + 1
            let (Some((q, v)), Some(tau)) = (samples[j].pose, samples[j + 1].tensions.as_ref())
            else {
                whole = false;
                break;
            };
            let Ok(kin) = robot.kinematics(&q) else {
                whole = false;
                break;
            };
            let tau = Tensions::<N>::from_fn(|i, _| tau[i]);
            let state = PlantState {
                pose: q,
                velocity: v,
            };
            let w = kin.cable_wrench(&tau) - robot.friction_wrench(&state.velocity);
            impulse += w.xy() * dt_of(j);
            j += 1;
        }
        let (Some((_, v0)), Some((_, v1))) = (samples[k].pose, samples[j].pose) else {
            k = j.max(k + 1);
            continue;
        };
        if whole && j > k && samples[j].t - t0 >= MASS_WINDOW_S - 1e-9 {
            let d = (v1 - v0).xy() + Vector2::new(0.0, robot.gravity * (samples[j].t - t0));
            rows.push((d, impulse));
        }
        k = j.max(k + 1);
    }
    let dd: Real = rows.iter().map(|(d, _)| d.norm_squared()).sum();
    let dw: Real = rows.iter().map(|(d, w)| d.dot(w)).sum();
    let m = if dd > 0.0 { dw / dd } else { Real::NAN };
    let sq = |mass: Real| -> Real {
        rows.iter()
            .map(|(d, w)| (w - d * mass).norm_squared())
            .sum()
    };
    let count = rows.len().max(1) as Real;
    let dof = (2.0 * rows.len() as Real - 1.0).max(1.0);
    Ok(Mass {
        estimate: m,
        standard_error: if dd > 0.0 {
            (sq(m) / dof / dd).sqrt()
        } else {
            Real::INFINITY
        },
        windows: rows.len(),
        rms_before: (sq(drawn_mass) / count).sqrt(),
        rms_after: (sq(m) / count).sqrt(),
    })
}
