//! Per-cycle metrics (docs/scenarios.md section 6): effort integrals, tracking errors, tension extremes.

use cdpr_core::math::{Real, Wrench};
use serde::{Deserialize, Serialize};

/// The metrics of one gait cycle. The sample at `t = c T` starts cycle `c + 1`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CycleMetrics {
    /// Cycle number, 1-based.
    pub cycle: u32,
    /// Control samples in the cycle.
    pub samples: u32,
    /// `sum |tau0_k| dt` (N s): the robot's effort.
    pub effort_integral: Real,
    /// `sum |f_hat_k| dt` (N s): the network's part.
    pub nn_effort_integral: Real,
    /// `sum |tau_s,k| dt` (N s): the subject's effort.
    pub subject_effort_integral: Real,
    /// `sqrt(mean |e_p|^2)` with `e_p = (e_x, e_y)` (m).
    pub rms_position_error_m: Real,
    /// `max |e_p|` (m).
    pub max_position_error_m: Real,
    /// `max |e_phi|` (rad).
    pub max_orientation_error_rad: Real,
    /// Least commanded tension (N).
    pub min_tension_n: Real,
    /// Greatest commanded tension (N).
    pub max_tension_n: Real,
    /// `|W|_F` after the cycle's last update.
    pub final_w_hat_norm: Real,
    /// Samples in which a tension was clamped at `tau_max`.
    pub saturated_samples: u32,
    /// Least wrench-closure margin (null-vector min / max) of the true pose; <= 0 means the
    /// body left the wrench-closure workspace.
    pub min_closure_margin: Real,
}

/// Accumulates [`CycleMetrics`] sample by sample (allocation-free).
#[derive(Clone, Debug)]
pub struct CycleAccumulator {
    m: CycleMetrics,
    sum_sq: Real,
}

impl CycleAccumulator {
    /// Starts cycle `cycle` (1-based).
    pub fn new(cycle: u32) -> Self {
        Self {
            m: CycleMetrics {
                cycle,
                min_tension_n: Real::INFINITY,
                max_tension_n: Real::NEG_INFINITY,
                min_closure_margin: Real::INFINITY,
                ..Default::default()
            },
            sum_sq: 0.0,
        }
    }

    /// Adds one control sample: errors `e` = true pose minus desired (m, m, rad).
    #[inline]
    pub fn add(
        &mut self,
        dt: Real,
        e: &Wrench,
        tau0: &Wrench,
        f_hat: &Wrench,
        subject: &Wrench,
        tensions: &[Real],
        saturated: bool,
    ) {
        let m = &mut self.m;
        m.samples += 1;
        m.effort_integral += tau0.norm() * dt;
        m.nn_effort_integral += f_hat.norm() * dt;
        m.subject_effort_integral += subject.norm() * dt;
        let ep2 = e.x * e.x + e.y * e.y;
        self.sum_sq += ep2;
        m.max_position_error_m = m.max_position_error_m.max(ep2.sqrt());
        m.max_orientation_error_rad = m.max_orientation_error_rad.max(e.z.abs());
        for &t in tensions {
            m.min_tension_n = m.min_tension_n.min(t);
            m.max_tension_n = m.max_tension_n.max(t);
        }
        if saturated {
            m.saturated_samples += 1;
        }
    }

    /// Adds the wrench-closure margin of the true pose.
    #[inline]
    pub fn add_margin(&mut self, margin: Real) {
        self.m.min_closure_margin = self.m.min_closure_margin.min(margin);
    }

    /// Whether no sample was added.
    pub fn is_empty(&self) -> bool {
        self.m.samples == 0
    }

    /// Closes the cycle with the weight norm after its last update.
    pub fn finish(mut self, final_w_hat_norm: Real) -> CycleMetrics {
        self.m.rms_position_error_m = (self.sum_sq / self.m.samples.max(1) as Real).sqrt();
        self.m.final_w_hat_norm = final_w_hat_norm;
        self.m
    }
}
