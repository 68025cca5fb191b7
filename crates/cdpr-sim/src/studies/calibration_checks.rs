//! What a calibration checks before and after its fit (docs/calibration.md, "Held out"):
//! every recorded value within physical bounds, the periods held out of the fit, and
//! whether the residuals that remain look like sensor noise or like a model that does
//! not describe the robot (a structural misfit).
//!
//! - **Held out**: the periods of every fifth second (`4 <= t mod 5 s < 5`) are left out
//!   of the fit; the length residual (and, with a pose sensor, the pose the calibrated
//!   geometry estimates from the lengths against the sensor's) is reported on them, with
//!   the drawn geometry and with the calibrated one.
//! - **Misfit**: noise is white from one period to the next, a model's error is not: it
//!   follows the pose, which moves little in a period, so the lag-one autocorrelation of the
//!   residuals is the share of their variance that is systematic. A systematic part above
//!   [`MISFIT_SYSTEMATIC_M`] is called a structural misfit; so is a held-out residual more
//!   than [`HELD_OUT_RATIO`] times the fitted one, a calibrated geometry that puts the
//!   held-out poses further from a pose sensor than the drawings did, and (when the
//!   encoders' step is known) a fitted residual below a tenth of their own quantisation
//!   (the estimated poses absorbed what the geometry got wrong).

use crate::SimError;
use crate::calibration::SensorSample;
use cdpr_core::math::Real;

/// Longest cable length a recording may hold (m).
pub const MAX_LENGTH_M: Real = 100.0;

/// Largest tension a recording may hold (N).
pub const MAX_TENSION_N: Real = 1e5;

/// Largest coordinate (m), angle (rad), speed (m/s) and angular speed (rad/s) of a pose
/// sensor's reading.
pub const MAX_POSE: [Real; 4] = [100.0, 100.0, 100.0, 1000.0];

/// Held out: the periods with `HELD_OUT_FROM <= t mod HELD_OUT_EVERY < HELD_OUT_EVERY` (s).
pub const HELD_OUT_EVERY: Real = 5.0;
/// See [`HELD_OUT_EVERY`].
pub const HELD_OUT_FROM: Real = 4.0;

/// The systematic part of the fitted residual (m RMS: the residual times the square root
/// of its lag-one autocorrelation) above which the model is called a misfit: 20 um, twice a
/// fine encoder's step.
pub const MISFIT_SYSTEMATIC_M: Real = 2e-5;

/// How far (m) a frame built from its drawings may be off them: a fit that moves an anchor
/// or an attachment further explains the lengths with a geometry that is not the robot's
/// (a point anchor standing in for a pulley's moving exit point, say).
pub const PLAUSIBLE_CHANGE_M: Real = 0.01;

/// RMS residual (m) below which no misfit is called (1 um: far below any encoder).
pub const MISFIT_FLOOR_M: Real = 1e-6;

/// A held-out residual this many times the fitted one is a misfit.
pub const HELD_OUT_RATIO: Real = 2.0;

/// Whether a period is held out of the fit.
pub fn held_out(t: Real) -> bool {
    t.rem_euclid(HELD_OUT_EVERY) >= HELD_OUT_FROM
}

/// Refuses a recording with a value outside physical bounds, naming the period (1-based,
/// in recording order, and its time) and the column (`t`, `x`, `l3`, `tau2`, ...).
pub fn check_samples(samples: &[SensorSample], cables: usize) -> Result<(), SimError> {
    let fail = |k: usize, t: Real, column: String, value: Real, bound: &str| SimError::Config {
        field: "calibrate".into(),
        message: format!(
            "period {} (t = {t} s) has {column} = {value:e}: {bound}",
            k + 1
        ),
    };
    let mut last_t = Real::NEG_INFINITY;
    for (k, s) in samples.iter().enumerate() {
        if !(s.t.is_finite() && s.t >= last_t) {
            return Err(fail(
                k,
                s.t,
                "t".into(),
                s.t,
                "the times must be finite and never go back",
            ));
        }
        last_t = s.t;
        if s.lengths.len() != cables {
            return Err(SimError::Config {
                field: "calibrate".into(),
                message: format!(
                    "period {} (t = {} s) has {} cable lengths, the robot {cables} cables",
                    k + 1,
                    s.t,
                    s.lengths.len()
                ),
            });
        }
        for (i, &l) in s.lengths.iter().enumerate() {
            if !(l > 0.0 && l <= MAX_LENGTH_M) {
                return Err(fail(
                    k,
                    s.t,
                    format!("l{}", i + 1),
                    l,
                    "a cable length must be above 0 and at most 100 m",
                ));
            }
        }
        if let Some(tau) = &s.tensions {
            for (i, &v) in tau.iter().enumerate() {
                if !(0.0..=MAX_TENSION_N).contains(&v) {
                    return Err(fail(
                        k,
                        s.t,
                        format!("tau{}", i + 1),
                        v,
                        "a tension must be from 0 to 1e5 N (a cable cannot push)",
                    ));
                }
            }
        }
        if let Some((q, v)) = &s.pose {
            let names = ["x", "y", "phi", "vx", "vy", "omega"];
            let bounds = [
                MAX_POSE[0],
                MAX_POSE[0],
                MAX_POSE[1],
                MAX_POSE[2],
                MAX_POSE[2],
                MAX_POSE[3],
            ];
            for (j, value) in q.iter().chain(v.iter()).enumerate() {
                if !(value.abs() <= bounds[j]) {
                    return Err(fail(
                        k,
                        s.t,
                        names[j].into(),
                        *value,
                        "a pose sensor's reading must be within 100 m, 100 rad, 100 m/s and 1000 rad/s",
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The lag-one autocorrelation of each cable's residual series (residuals ordered period
/// by period, `cables` a period), and the largest of them.
pub fn residual_autocorrelation(residuals: &[Real], cables: usize) -> Real {
    let periods = residuals.len() / cables.max(1);
    if periods < 3 {
        return 0.0;
    }
    (0..cables)
        .map(|i| {
            let r = |k: usize| residuals[k * cables + i];
            let mean = (0..periods).map(r).sum::<Real>() / periods as Real;
            let var: Real = (0..periods).map(|k| (r(k) - mean).powi(2)).sum();
            if var <= 0.0 {
                return 0.0;
            }
            let cov: Real = (1..periods)
                .map(|k| (r(k) - mean) * (r(k - 1) - mean))
                .sum();
            cov / var
        })
        .fold(Real::NEG_INFINITY, Real::max)
}

/// What the held-out periods and the residuals say of a fit.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct Validation {
    /// Periods held out of the fit.
    pub held_out_samples: usize,
    /// RMS length residual of the held-out periods with the drawn geometry (m).
    pub held_out_length_rms_before_m: Real,
    /// The same with the calibrated geometry (m).
    pub held_out_length_rms_after_m: Real,
    /// With a pose sensor: RMS distance between the pose the geometry estimates from the
    /// held-out lengths and the sensor's, with the drawn geometry (m).
    pub held_out_pose_rms_before_m: Option<Real>,
    /// The same with the calibrated geometry (m).
    pub held_out_pose_rms_after_m: Option<Real>,
    /// The largest lag-one autocorrelation of a cable's fitted residuals.
    pub residual_autocorrelation: Real,
}

/// The structural-misfit warnings a validated fit earns (none when the residuals look
/// like noise); `fitted_rms` is the fit's RMS length residual (m).
pub fn misfit_warnings(v: &Validation, fitted_rms: Real) -> Vec<String> {
    let mut w = Vec::new();
    let systematic = systematic_rms(fitted_rms, v.residual_autocorrelation);
    if systematic > MISFIT_SYSTEMATIC_M {
        w.push(format!(
            "structural misfit: {:.3} mm RMS of the {:.3} mm length residual follows the motion (lag-one autocorrelation {:.2}; noise gives about 0): the model does not describe this robot (attachment points, pulleys, cable stretch or an encoder's scale), and the estimates absorb it beyond the standard errors shown",
            systematic * 1e3,
            fitted_rms * 1e3,
            v.residual_autocorrelation
        ));
    }
    if v.held_out_samples > 0
        && v.held_out_length_rms_after_m > HELD_OUT_RATIO * fitted_rms.max(MISFIT_FLOOR_M)
    {
        w.push(format!(
            "structural misfit: the held-out periods leave {:.4} mm RMS, more than {HELD_OUT_RATIO} times the fitted {:.4} mm: the fit describes the periods it saw, not the robot",
            v.held_out_length_rms_after_m * 1e3,
            fitted_rms * 1e3
        ));
    }
    if let (Some(before), Some(after)) = (v.held_out_pose_rms_before_m, v.held_out_pose_rms_after_m)
    {
        if after > before {
            w.push(format!(
                "structural misfit: on the held-out periods the calibrated geometry puts the body {:.3} mm RMS from the pose sensor, the drawings {:.3} mm: the calibration made the poses worse (the model does not describe this robot)",
                after * 1e3,
                before * 1e3
            ));
        }
    }
    w
}

/// The part (m RMS) of a residual of RMS `rms` that follows the motion, from its lag-one
/// autocorrelation `rho`: noise is white, so `rho` is the share of the variance that is
/// systematic.
pub fn systematic_rms(rms: Real, rho: Real) -> Real {
    rms * rho.max(0.0).sqrt()
}

/// The warning of a fitted residual (m) far below what encoders of step `resolution` (m)
/// leave by their quantisation alone (`resolution / sqrt 12`): the estimated poses
/// absorbed what the geometry got wrong.
pub fn quantisation_warning(fitted_rms: Real, resolution: Real) -> Option<String> {
    let floor = resolution / 12f64.sqrt();
    (resolution > 0.0 && fitted_rms < 0.1 * floor).then(|| {
        format!(
            "structural misfit: the fitted residual ({:.4} mm RMS) is far below what the encoders' {:.3} mm steps leave ({:.4} mm): the estimated poses absorbed what the geometry got wrong; check the result with a pose sensor",
            fitted_rms * 1e3,
            resolution * 1e3,
            floor * 1e3
        )
    })
}

/// The warnings of points a fit moved further than [`PLAUSIBLE_CHANGE_M`] from their
/// drawings: `moved` holds per cable the anchor's and the attachment's displacement (m).
pub fn implausible_changes(moved: &[(Real, Real)]) -> Vec<String> {
    let mut w = Vec::new();
    for (i, &(anchor, attachment)) in moved.iter().enumerate() {
        for (what, d) in [("anchor", anchor), ("attachment", attachment)] {
            if d > PLAUSIBLE_CHANGE_M {
                w.push(format!(
                    "structural misfit suspected: the fit moved cable {}'s {what} {:.1} mm from its drawing, further than a frame built from drawings is off ({:.0} mm): the model may lack what the robot has (a pulley's moving exit point, another attachment), and its estimates stand in for it",
                    i + 1,
                    d * 1e3,
                    PLAUSIBLE_CHANGE_M * 1e3
                ));
            }
        }
    }
    w
}
