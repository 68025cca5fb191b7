//! The study tables written as CSV: a sweep's `sweep.csv` (also `reproduce`'s ability
//! sweep), with the metrics a sweep reports.

use cdpr_sim::sweep::{ParamRange, SweepPoint};
use std::fmt::Write;

/// `v` rounded to 4 significant digits, in its short form (`176.6`, `0.01708`, `1e-300`):
/// how the terminal's tables and the report print a measured number.
pub(crate) fn sig4(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return cdpr_core::math::Short(v).to_string();
    }
    let scale = 10f64.powi((3 - v.abs().log10().floor() as i32).clamp(-300, 300));
    let r = (v * scale).round() / scale;
    cdpr_core::math::Short(if r.is_finite() { r } else { v }).to_string()
}

/// The metrics a sweep reports, with units: (column, label, getter).
pub(crate) type MetricColumn = (
    &'static str,
    &'static str,
    fn(&cdpr_sim::metrics::CycleMetrics) -> f64,
);

pub(crate) const METRICS: [MetricColumn; 14] = [
    ("effort_integral", "robot effort sum |tau0| dt (N s)", |m| {
        m.effort_integral
    }),
    (
        "assistance_integral",
        "assistance beyond weight support (N s)",
        |m| m.assistance_integral,
    ),
    (
        "weight_support_integral",
        "weight support by the robot (N s)",
        |m| m.weight_support_integral,
    ),
    (
        "nn_effort_integral",
        "network effort sum |f_hat| dt (N s)",
        |m| m.nn_effort_integral,
    ),
    ("nn_share", "network share of the effort", |m| {
        m.nn_share.unwrap_or(f64::NAN)
    }),
    (
        "subject_effort_integral",
        "subject effort sum |tau_s| dt (N s)",
        |m| m.subject_effort_integral,
    ),
    ("rms_position_error_m", "RMS position error (m)", |m| {
        m.rms_position_error_m
    }),
    ("rms_e_x_m", "RMS error e_x (m)", |m| m.rms_e_x_m),
    ("rms_e_y_m", "RMS error e_y (m)", |m| m.rms_e_y_m),
    ("rms_e_phi_rad", "RMS error e_phi (rad)", |m| {
        m.rms_e_phi_rad
    }),
    ("max_position_error_m", "max position error (m)", |m| {
        m.max_position_error_m
    }),
    ("max_tension_n", "max tension (N)", |m| m.max_tension_n),
    (
        "p99_tension_rate_n_per_ms",
        "p99 tension rate (N/ms)",
        |m| m.p99_tension_rate_n_per_ms,
    ),
    (
        "f_hat_flip_fraction",
        "share of samples where f_hat reverses",
        |m| m.f_hat_flip_fraction,
    ),
];

/// sweep.csv: one row per point, the swept values, law, status, every metric and the reason
/// of a failed point (also the ability sweep of `reproduce`).
pub(crate) fn sweep_csv(params: &[ParamRange], points: &[SweepPoint]) -> String {
    let mut s = String::new();
    for p in params {
        let _ = write!(s, "{},", p.label());
    }
    s.push_str("law,status");
    for (col, _, _) in METRICS {
        let _ = write!(s, ",{col}");
    }
    s.push_str(",min_tension_n,final_w_hat_norm,chatter,cycles_to_converge,asymptotic_rms_position_error_m,reason\n");
    for p in points {
        for (_, v) in &p.values {
            let _ = write!(s, "{v},");
        }
        match &p.result {
            Ok(m) => {
                let _ = write!(s, "{},ok", p.law);
                for (_, _, get) in METRICS {
                    let _ = write!(s, ",{}", get(m));
                }
                let c = &p.convergence;
                let opt = |v: Option<String>| v.unwrap_or_default();
                let _ = writeln!(
                    s,
                    ",{},{},{},{},{},",
                    m.min_tension_n,
                    m.final_w_hat_norm,
                    m.chatter,
                    opt(c.cycles_to_converge.map(|v| v.to_string())),
                    opt(c.asymptotic_rms_position_error_m.map(|v| v.to_string()))
                );
            }
            Err(e) => {
                let _ = write!(s, "{},failed", p.law);
                for _ in 0..METRICS.len() + 5 {
                    s.push(',');
                }
                let _ = writeln!(s, ",\"{}\"", e.replace('"', "'"));
            }
        }
    }
    s
}
