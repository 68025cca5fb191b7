//! Need-matching: the assistance a run gave against what its subject could not provide
//! (docs/laws.md, "Metrics").
//!
//! The subject's **deficit** is the wrench the desired motion needs less what the subject
//! model gives on the desired path: `D(t) = W_d(t) - tau_s(q_d)`, `W_d = M q''_d + F_d q'_d + G`
//! of the plant's robot. For the able subject `tau_s(q_d) = a W_d`, so `D = (1 - a) W_d`,
//! the command of the exact-deficit assistant `tau0 = -D` (the `ideal` row). The
//! **assistance** is the cables' wrench `A = -tau0`, **phase-averaged**: the samples of the
//! measured cycles are binned by gait phase ([`PHASE_BINS`] bins) and each bin's mean taken,
//! so zero-mean noise on the command averages out instead of counting as assistance.
//! Over the forces (x and y, N):
//!
//! - `need_ratio = sum_b A_b . D_b / sum_b |D_b|^2`: 1 gives the deficit, 0 nothing;
//! - `need_rms = sqrt(mean_b |A_b - D_b|^2)` (N);
//! - `need_matching = 1 - need_rms / sqrt(mean_b |D_b|^2)`: 1 for the exact deficit, 0 for
//!   no assistance at all (or as far off the other way), below 0 further off;
//! - `phase_assistance`: `sum_b |A_b - h_b| T / bins` (N s a cycle), `h_b` the part of `A_b`
//!   along `G` clamped to `[0, |G|]` that holds the weight (the old assistance beyond weight
//!   support, of the phase-averaged force);
//! - `phase_force`: `sum_b |A_b| T / bins` (N s a cycle), weight support included: the
//!   benchmark's tuner minimises it, so that a law cannot buy its error limit with weight
//!   support the subject did not need.
//!
//! The measured cycles are the last `ceil(n / 2)` of a run's `n` (from 5: the 3rd to 5th).

use crate::run::{Resolved, RunSummary, run_resolved};
use crate::subject::Subject;
use crate::{Scenario, SimError};
use cdpr_core::controller::DesiredState;
use cdpr_core::math::{Real, Vector2, Wrench};
use serde::Serialize;

/// Phase bins of one cycle for the phase average (30 ms each on the 3 s gait).
pub const PHASE_BINS: usize = 100;

/// What one run's need-matching measured (NaN where it could not: no measured cycle).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct NeedStats {
    /// `need_matching` (see the module documentation).
    pub need_matching: Real,
    /// `need_ratio`.
    pub need_ratio: Real,
    /// `need_rms` (N).
    pub need_rms_n: Real,
    /// The deficit's `sum_b |D_b| T / bins` (N s a cycle).
    pub deficit_n_s: Real,
    /// The phase-averaged assistance beyond weight support (N s a cycle).
    pub phase_assistance_n_s: Real,
    /// The phase-averaged force of the robot on the body, weight support included,
    /// `sum_b |A_b| T / bins` (N s a cycle): what the tuner minimises, so that holding a
    /// weight the subject could carry is not free.
    pub phase_force_n_s: Real,
}

impl NeedStats {
    /// Nothing measured (a failed run, or a run without the observer).
    pub fn unmeasured() -> Self {
        Self {
            need_matching: Real::NAN,
            need_ratio: Real::NAN,
            need_rms_n: Real::NAN,
            deficit_n_s: Real::NAN,
            phase_assistance_n_s: Real::NAN,
            phase_force_n_s: Real::NAN,
        }
    }
}

/// The subject's deficit `W_d - tau_s(q_d)` (N, N, N m) at `t`.
pub fn deficit(
    robot: &crate::robot_file::RobotFile,
    subject: &Subject,
    t: Real,
    d: &DesiredState,
) -> Wrench {
    let m = Wrench::new(robot.mass, robot.mass, robot.inertia);
    let g = Wrench::new(0.0, robot.mass * robot.gravity, 0.0);
    let needed =
        m.component_mul(&d.acceleration) + robot.viscous_friction.component_mul(&d.velocity) + g;
    let given = match subject {
        Subject::Passive => Wrench::zeros(),
        Subject::Resisting { fraction } => -needed * *fraction,
        Subject::Able { ability, .. } => needed * *ability,
        Subject::Recorded {
            wrench,
            ability,
            period,
        } => wrench.at_phase((t / period).rem_euclid(1.0)) * *ability,
    };
    needed - given
}

/// The observer that bins assistance and deficit by phase over the measured cycles.
struct NeedObserver<'a> {
    robot: &'a crate::robot_file::RobotFile,
    subject: &'a Subject,
    first_cycle: u32,
    period: Real,
    /// Per bin: sum of A (x, y), sum of D (x, y), samples.
    bins: Vec<(Vector2, Vector2, u32)>,
}

impl crate::run::Observer for NeedObserver<'_> {
    fn begin(&mut self, info: &crate::run::RunInfo) -> Result<(), SimError> {
        self.first_cycle = info.cycles - info.cycles.div_ceil(2) + 1;
        self.period = info.period;
        Ok(())
    }

    fn sample(&mut self, s: &crate::run::SampleView<'_>) -> Result<(), SimError> {
        if s.cycle < self.first_cycle || !s.controlled {
            return Ok(());
        }
        let phase = (s.t / self.period).rem_euclid(1.0);
        let b = ((phase * PHASE_BINS as Real) as usize).min(PHASE_BINS - 1);
        let d = deficit(self.robot, self.subject, s.t, s.desired);
        let bin = &mut self.bins[b];
        bin.0 += Vector2::new(-s.control.tau0.x, -s.control.tau0.y);
        bin.1 += Vector2::new(d.x, d.y);
        bin.2 += 1;
        Ok(())
    }
}

impl NeedObserver<'_> {
    fn stats(&self) -> NeedStats {
        let g = Vector2::new(0.0, self.robot.mass * self.robot.gravity);
        let (g_norm, g_unit) = (g.norm(), g.normalize());
        let (mut ad, mut dd, mut diff, mut dsum, mut beyond, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0);
        let mut force = 0.0;
        for (a, d, k) in &self.bins {
            if *k == 0 {
                continue;
            }
            let (a, d) = (a / *k as Real, d / *k as Real);
            ad += a.dot(&d);
            dd += d.norm_squared();
            diff += (a - d).norm_squared();
            dsum += d.norm();
            let hold = a.dot(&g_unit).clamp(0.0, g_norm);
            beyond += (a - g_unit * hold).norm();
            force += a.norm();
            n += 1;
        }
        if n == 0 {
            return NeedStats::unmeasured();
        }
        let n = n as Real;
        let need_rms = (diff / n).sqrt();
        let dt = self.period / PHASE_BINS as Real;
        NeedStats {
            need_matching: 1.0 - need_rms / (dd / n).sqrt(),
            need_ratio: ad / dd,
            need_rms_n: need_rms,
            deficit_n_s: dsum * dt,
            phase_assistance_n_s: beyond * dt,
            phase_force_n_s: force * dt,
        }
    }
}

/// Runs `scenario` (summary only) and measures its need-matching.
pub fn run_with_need(scenario: &Scenario) -> Result<(RunSummary, NeedStats), SimError> {
    let resolved = Resolved::load(scenario, None)?;
    let robot = resolved.true_robot.as_ref().unwrap_or(&resolved.robot);
    let mut obs = NeedObserver {
        robot,
        subject: &resolved.subject,
        first_cycle: 1,
        period: 1.0,
        bins: vec![(Vector2::zeros(), Vector2::zeros(), 0); PHASE_BINS],
    };
    let summary = run_resolved(&resolved, None, &mut obs)?;
    Ok((summary, obs.stats()))
}

/// The exact-deficit assistant's row for the subject of `scenario` (the `ideal` reference):
/// by construction `need_matching = 1`, `need_ratio = 1`; its assistance is the deficit's,
/// sampled every control period over one cycle (no run: nothing to track).
pub fn ideal(scenario: &Scenario) -> Result<NeedStats, SimError> {
    let resolved = Resolved::load(scenario, None)?;
    let robot = resolved.true_robot.as_ref().unwrap_or(&resolved.robot);
    let period = resolved.trajectory.period();
    let dt = resolved.scenario.simulation.dt;
    let mut obs = NeedObserver {
        robot,
        subject: &resolved.subject,
        first_cycle: 1,
        period,
        bins: vec![(Vector2::zeros(), Vector2::zeros(), 0); PHASE_BINS],
    };
    let steps = (period / dt).round() as usize;
    for k in 0..steps {
        let t = k as Real * dt;
        let d = resolved.trajectory.sample(t);
        let w = deficit(robot, &resolved.subject, t, &d);
        let phase = (t / period).rem_euclid(1.0);
        let b = ((phase * PHASE_BINS as Real) as usize).min(PHASE_BINS - 1);
        let bin = &mut obs.bins[b];
        bin.0 += Vector2::new(w.x, w.y);
        bin.1 += Vector2::new(w.x, w.y);
        bin.2 += 1;
    }
    Ok(obs.stats())
}
