//! Per-cycle and per-run metrics (docs/scenarios.md section 6): effort integrals and their
//! split into weight support and the rest, per-axis tracking errors, tension extremes and
//! rates, convergence and the chatter flag.

use cdpr_core::math::{Pose, Real, Wrench};
use cdpr_core::supervisor::SupervisorState;
use serde::{Deserialize, Serialize};

/// The gait cycle (from 1) that session time `time` (s) lies in, for a gait of `period` s:
/// the one definition behind summary.json's cycles (simulate and serve) and the view's
/// `cycle` column. Session time, not trajectory time: a cycle is `period` seconds of the
/// session whether the law ran or the supervisor held, so a held stretch stays in the
/// cycle it happened in. The 1e-9 keeps `k dt` that lands on a boundary in the later cycle.
pub fn cycle_of(time: Real, period: Real) -> u32 {
    (time / period + 1e-9).floor() as u32 + 1
}

/// The error tunnel (m) of the paper's dead zone: with its `gamma = 120 1/m^3`, the dead zone
/// `tanh(gamma x^3)` passes 1.5% of the error at 0.05 m and 12% at 0.1 m, so an RMS
/// position error under 0.05 m is what the AAN law leaves alone by design. One definition
/// for the convergence metric, the report, the robustness verdicts and the figures.
pub const DEAD_ZONE_M: Real = 0.05;

/// Tension rate (N/ms) whose 99th percentile over a cycle flags chatter. Measured here
/// (docs/scenario.md, "Chatter"): the paper's sim1-sim3 stay at or under 0.51 N/ms in every
/// cycle; two user gaits (the paper's gait at T = 2 s and 1.5 s with the hip at 0.90 m) chatter
/// at 8-22 N/ms with a raw `e_ddot`, and stay under 1.6 N/ms with `accel_filter_time = 5 ms`.
/// 5 N/ms leaves a factor of 3 to the smooth runs and 1.6 to the mildest chatter.
pub const CHATTER_TENSION_RATE_N_PER_MS: Real = 5.0;

/// Fraction of a cycle's samples in which a component of `f_hat` reverses its step (up then
/// down, both steps larger than [`FLIP_STEP`]) that flags chatter. Smooth runs stay at or
/// under 0.7% (sim2 and sim3 in their first cycle, the start from sim1's weights; sim1 and
/// the filtered user gaits 0); the chattering user gaits reverse in 3.6-43% of samples.
pub const CHATTER_FLIP_FRACTION: Real = 0.02;

/// Least step (N, or N m) of an `f_hat` component that counts toward a flip: smaller
/// reversals are the network's smooth adaptation and numerical noise.
pub const FLIP_STEP: Real = 0.5;

/// The metrics of one gait cycle. The sample at `t = c T` starts cycle `c + 1`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CycleMetrics {
    /// Cycle number, 1-based.
    pub cycle: u32,
    /// Control samples in the cycle.
    pub samples: u32,
    /// `sum |tau0_k| dt` (N s): the robot's effort. In a period the controller was not in
    /// the loop (the supervisor holding), `tau0_k` is what the cables did: `J^T tau` of the
    /// applied tensions at the true pose, so a held body is not reported as free.
    pub effort_integral: Real,
    /// The part of the effort that holds the body's weight (N s): `sum s_k dt`, with `s_k`
    /// the component of the cables' wrench `-tau0_k` along the gravity wrench `G` (the
    /// body's weight, upward support), clamped to `[0, |G|]`.
    #[serde(default)]
    pub weight_support_integral: Real,
    /// The assistance beyond weight support (N s): `sum |tau0_k + s_k G/|G|| dt`. This is
    /// what ranks assistance when the robot also carries the limb.
    #[serde(default)]
    pub assistance_integral: Real,
    /// `sum |f_hat_k| dt` (N s): the network's part.
    pub nn_effort_integral: Real,
    /// `nn_effort_integral / effort_integral`; `None` when the robot did nothing.
    #[serde(default)]
    pub nn_share: Option<Real>,
    /// `sum |tau_s,k| dt` (N s): the subject's effort.
    pub subject_effort_integral: Real,
    /// `sqrt(mean |e_p|^2)` with `e_p = (e_x, e_y)` (m). This and every tracking metric
    /// below (RMS and max of the errors) are taken over the controlling samples
    /// ([`controlling_samples`](Self::controlling_samples)), or over all samples of a cycle
    /// with none.
    pub rms_position_error_m: Real,
    /// `max |e_p|` (m).
    pub max_position_error_m: Real,
    /// `sqrt(mean e_x^2)` (m).
    #[serde(default)]
    pub rms_e_x_m: Real,
    /// `sqrt(mean e_y^2)` (m).
    #[serde(default)]
    pub rms_e_y_m: Real,
    /// `sqrt(mean e_phi^2)` (rad).
    #[serde(default)]
    pub rms_e_phi_rad: Real,
    /// `max |e_x|` (m).
    #[serde(default)]
    pub max_e_x_m: Real,
    /// `max |e_y|` (m).
    #[serde(default)]
    pub max_e_y_m: Real,
    /// `max |e_phi|` (rad).
    pub max_orientation_error_rad: Real,
    /// Least commanded tension (N).
    pub min_tension_n: Real,
    /// Greatest commanded tension (N).
    pub max_tension_n: Real,
    /// Greatest change of a commanded tension from one sample to the next (N/ms).
    #[serde(default)]
    pub max_tension_rate_n_per_ms: Real,
    /// 99th percentile over the cycle's samples of the greatest change of a commanded
    /// tension (N/ms).
    #[serde(default)]
    pub p99_tension_rate_n_per_ms: Real,
    /// Fraction of the samples in which a component of `f_hat` reversed its step (see
    /// [`FLIP_STEP`]).
    #[serde(default)]
    pub f_hat_flip_fraction: Real,
    /// Whether this cycle chattered: [`CHATTER_TENSION_RATE_N_PER_MS`] or
    /// [`CHATTER_FLIP_FRACTION`] exceeded.
    #[serde(default)]
    pub chatter: bool,
    /// `|W|_F` after the cycle's last update.
    pub final_w_hat_norm: Real,
    /// Samples in which a tension was clamped at `tau_max`.
    pub saturated_samples: u32,
    /// Least wrench-closure margin (null-vector min / max) of the true pose; <= 0 means the
    /// body left the wrench-closure workspace.
    pub min_closure_margin: Real,
    /// Samples in which the supervisor was `running` (the controller in the loop; every
    /// sample of an unsupervised run).
    #[serde(default)]
    pub controlling_samples: u32,
    /// The share of the cycle's samples in each supervisor state.
    #[serde(default)]
    pub state_shares: StateShares,
    /// Whether the supervisor held in the cycle (a period `degraded` or `holding`), or the
    /// law never ran in it: such a cycle never counts as converged. `ready` at a session's
    /// start (the approach before the law takes over) is not a hold; it counted as one
    /// until 2026-12-16, and the first cycle of every clean `serve` session was held.
    #[serde(default)]
    pub held: bool,
}

/// The share of a cycle's samples (0 to 1) in each supervisor state, after the period.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct StateShares {
    /// Not started: holding where first measured.
    pub ready: Real,
    /// The controller in the loop.
    pub running: Real,
    /// A cable lost, the others holding.
    pub degraded: Real,
    /// A fault tripped: holding.
    pub holding: Real,
}

/// One control sample as the metrics see it.
#[derive(Clone, Copy, Debug)]
pub struct MetricSample<'a> {
    /// Control period (s).
    pub dt: Real,
    /// Pose error, true pose minus desired (m, m, rad).
    pub error: &'a Pose,
    /// The robot's wrench `tau0`; when the controller did not run, `J^T tau` of the
    /// tensions the cables applied (what they did, see [`CycleMetrics::effort_integral`]).
    pub tau0: &'a Wrench,
    /// The network's output `f_hat` (zero when the controller did not run).
    pub f_hat: &'a Wrench,
    /// The subject's wrench.
    pub subject: &'a Wrench,
    /// The gravity wrench `G` of the body (N, N, N m).
    pub gravity: &'a Wrench,
    /// Commanded tensions (N).
    pub tensions: &'a [Real],
    /// A tension was clamped at `tau_max`.
    pub saturated: bool,
}

use cdpr_core::robot::MAX_CABLES;

/// What the rate and flip statistics remember of the previous sample, across cycles.
#[derive(Clone, Copy, Debug, Default)]
struct Previous {
    tensions: Option<[Real; MAX_CABLES]>,
    f_hat: Option<Wrench>,
    f_hat_step: Wrench,
}

/// Accumulates [`CycleMetrics`] sample by sample. Allocates once per cycle (the tension
/// rates, for their percentile), nothing per sample.
#[derive(Clone, Debug)]
pub struct CycleAccumulator {
    m: CycleMetrics,
    /// Tracking over the controlling samples, and over all (for a cycle with none).
    controlling: Tracking,
    all: Tracking,
    /// Samples added with a measurement ([`CycleAccumulator::add_in`]).
    measured: u32,
    states: [u32; 4],
    flips: u32,
    rates: Vec<Real>,
    previous: Previous,
}

impl CycleAccumulator {
    /// Starts cycle `cycle` (1-based) of a new run.
    pub fn new(cycle: u32) -> Self {
        Self::after(cycle, Previous::default())
    }

    fn after(cycle: u32, previous: Previous) -> Self {
        Self {
            m: CycleMetrics {
                cycle,
                min_tension_n: Real::INFINITY,
                max_tension_n: Real::NEG_INFINITY,
                min_closure_margin: Real::INFINITY,
                ..Default::default()
            },
            controlling: Tracking::default(),
            all: Tracking::default(),
            measured: 0,
            states: [0; 4],
            flips: 0,
            rates: Vec::with_capacity(4096),
            previous,
        }
    }

    /// Adds one control sample with the controller in the loop (`running`).
    #[inline]
    pub fn add(&mut self, s: &MetricSample<'_>) {
        self.add_in(s, SupervisorState::Running);
    }

    /// Adds one control sample, after which the supervisor was in `state`: its tracking
    /// error counts only when `running`.
    #[inline]
    pub fn add_in(&mut self, s: &MetricSample<'_>, state: SupervisorState) {
        let dt = s.dt;
        let m = &mut self.m;
        let e = s.error;
        m.samples += 1;
        self.measured += 1;
        self.states[state_index(state)] += 1;
        if state == SupervisorState::Running {
            m.controlling_samples += 1;
            self.controlling.add(e);
        }
        self.all.add(e);
        m.effort_integral += s.tau0.norm() * dt;
        let g = s.gravity.norm();
        if g > 0.0 {
            // the cables apply -tau0 (J^T tau = tau0); holding the weight is -tau0 along G
            let up = s.gravity / g;
            let support = (-s.tau0).dot(&up).clamp(0.0, g);
            m.weight_support_integral += support * dt;
            m.assistance_integral += (s.tau0 + up * support).norm() * dt;
        } else {
            m.assistance_integral += s.tau0.norm() * dt;
        }
        m.nn_effort_integral += s.f_hat.norm() * dt;
        m.subject_effort_integral += s.subject.norm() * dt;
        for &t in s.tensions {
            m.min_tension_n = m.min_tension_n.min(t);
            m.max_tension_n = m.max_tension_n.max(t);
        }
        if s.saturated {
            m.saturated_samples += 1;
        }
        let p = &mut self.previous;
        let mut now = [0.0; MAX_CABLES];
        let n = s.tensions.len().min(MAX_CABLES);
        now[..n].copy_from_slice(&s.tensions[..n]);
        if let Some(before) = p.tensions {
            let step = (0..n)
                .map(|i| (now[i] - before[i]).abs())
                .fold(0.0, Real::max);
            // N per ms
            let rate = step / (dt * 1000.0);
            m.max_tension_rate_n_per_ms = m.max_tension_rate_n_per_ms.max(rate);
            self.rates.push(rate);
        }
        p.tensions = Some(now);
        if let Some(before) = p.f_hat {
            let step = s.f_hat - before;
            let reversed = step.iter().zip(p.f_hat_step.iter()).any(|(a, b)| {
                a.abs() > FLIP_STEP && b.abs() > FLIP_STEP && a.signum() != b.signum()
            });
            self.flips += reversed as u32;
            p.f_hat_step = step;
        }
        p.f_hat = Some(*s.f_hat);
    }

    /// Adds the wrench-closure margin of the true pose.
    #[inline]
    pub fn add_margin(&mut self, margin: Real) {
        self.m.min_closure_margin = self.m.min_closure_margin.min(margin);
    }

    /// Adds a period without a measurement (a robot that fell silent, in `serve`), after
    /// which the supervisor was in `state`: it counts in `samples` and the state shares (so
    /// a hold after the robot went quiet makes the cycle held), in nothing that needs the
    /// pose. The simulator always knows its pose and never calls this.
    pub fn add_unmeasured(&mut self, state: SupervisorState) {
        self.m.samples += 1;
        self.states[state_index(state)] += 1;
    }

    /// Whether no sample was added.
    pub fn is_empty(&self) -> bool {
        self.m.samples == 0
    }

    /// Closes the cycle with the weight norm after its last update and starts cycle `next`,
    /// which keeps the last sample (the rates across the boundary count).
    pub fn close(&mut self, final_w_hat_norm: Real, next: u32) -> CycleMetrics {
        let next = Self::after(next, self.previous);
        std::mem::replace(self, next).finish(final_w_hat_norm)
    }

    /// Closes the cycle with the weight norm after its last update.
    pub fn finish(mut self, final_w_hat_norm: Real) -> CycleMetrics {
        let m = &mut self.m;
        let n = m.samples.max(1) as Real;
        let (tracking, count) = if m.controlling_samples > 0 {
            (&self.controlling, m.controlling_samples)
        } else {
            (&self.all, self.measured)
        };
        let nt = count.max(1) as Real;
        let sq = &tracking.sq;
        m.rms_position_error_m = ((sq[0] + sq[1]) / nt).sqrt();
        m.rms_e_x_m = (sq[0] / nt).sqrt();
        m.rms_e_y_m = (sq[1] / nt).sqrt();
        m.rms_e_phi_rad = (sq[2] / nt).sqrt();
        m.max_position_error_m = tracking.max_position;
        m.max_e_x_m = tracking.max_abs[0];
        m.max_e_y_m = tracking.max_abs[1];
        m.max_orientation_error_rad = tracking.max_abs[2];
        let share = |k: usize| self.states[k] as Real / n;
        m.state_shares = StateShares {
            ready: share(0),
            running: share(1),
            degraded: share(2),
            holding: share(3),
        };
        m.held = self.states[2] + self.states[3] > 0 || m.controlling_samples == 0;
        m.nn_share = (m.effort_integral > 0.0).then(|| m.nn_effort_integral / m.effort_integral);
        m.p99_tension_rate_n_per_ms = percentile(&mut self.rates, 0.99);
        m.f_hat_flip_fraction = self.flips as Real / self.measured.max(1) as Real;
        m.chatter = m.p99_tension_rate_n_per_ms > CHATTER_TENSION_RATE_N_PER_MS
            || m.f_hat_flip_fraction > CHATTER_FLIP_FRACTION;
        m.final_w_hat_norm = final_w_hat_norm;
        self.m
    }
}

/// Sums of squares and maxima of the tracking error over some samples.
#[derive(Clone, Copy, Debug, Default)]
struct Tracking {
    sq: [Real; 3],
    max_position: Real,
    max_abs: [Real; 3],
}

impl Tracking {
    #[inline]
    fn add(&mut self, e: &Pose) {
        for (acc, v) in self.sq.iter_mut().zip(e.iter()) {
            *acc += v * v;
        }
        self.max_position = self.max_position.max(e.xy().norm());
        for (m, v) in self.max_abs.iter_mut().zip(e.iter()) {
            *m = m.max(v.abs());
        }
    }
}

fn state_index(state: SupervisorState) -> usize {
    match state {
        SupervisorState::Ready => 0,
        SupervisorState::Running => 1,
        SupervisorState::Degraded => 2,
        SupervisorState::Holding => 3,
    }
}

/// The `q` quantile (nearest rank) of `values`, 0 when empty. Reorders `values`.
fn percentile(values: &mut [Real], q: Real) -> Real {
    if values.is_empty() {
        return 0.0;
    }
    let k = ((q * values.len() as Real).ceil() as usize).clamp(1, values.len()) - 1;
    let (_, v, _) = values.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *v
}

/// How a run converged (docs/scenarios.md section 6).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Convergence {
    /// The tunnel the RMS position error must stay in (m): [`DEAD_ZONE_M`], or a patient's
    /// dead-zone width ([`Convergence::within`]).
    pub tunnel_m: Real,
    /// The first cycle from which every cycle's RMS position error stays inside the tunnel
    /// and none is held ([`CycleMetrics::held`]); `None` when the last cycle is outside it or
    /// held (or there is none).
    pub cycles_to_converge: Option<u32>,
    /// The asymptotic RMS position error (m): the mean over the last quarter of the cycles
    /// (at least the last one), which separates final accuracy from learning speed.
    pub asymptotic_rms_position_error_m: Option<Real>,
}

impl Convergence {
    /// The convergence of a run from its cycles, in order.
    pub fn of(cycles: &[CycleMetrics]) -> Self {
        Self::within(cycles, DEAD_ZONE_M)
    }

    /// The convergence of a run into a tunnel `tunnel_m` wide (a patient's dead zone).
    pub fn within(cycles: &[CycleMetrics], tunnel_m: Real) -> Self {
        let inside = |c: &CycleMetrics| !c.held && c.rms_position_error_m <= tunnel_m;
        let from = cycles.iter().rposition(|c| !inside(c)).map_or(0, |i| i + 1);
        let tail = (cycles.len() / 4).max(1).min(cycles.len());
        let last = &cycles[cycles.len() - tail..];
        Self {
            tunnel_m,
            cycles_to_converge: cycles.get(from).map(|c| c.cycle),
            asymptotic_rms_position_error_m: (!last.is_empty()).then(|| {
                last.iter().map(|c| c.rms_position_error_m).sum::<Real>() / last.len() as Real
            }),
        }
    }
}

/// The chatter verdict of a run: which cycles chattered, and the one-line warning.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Chatter {
    /// Cycles (1-based) flagged.
    pub cycles: Vec<u32>,
    /// Greatest p99 tension rate of any cycle (N/ms).
    pub p99_tension_rate_n_per_ms: Real,
    /// Greatest f_hat flip fraction of any cycle.
    pub f_hat_flip_fraction: Real,
    /// The warning, when any cycle chattered.
    pub warning: Option<String>,
}

impl Chatter {
    /// The chatter verdict from a run's cycles; `accel_filter_time` is the scenario's (s).
    pub fn of(cycles: &[CycleMetrics], accel_filter_time: Real) -> Self {
        let flagged: Vec<u32> = cycles
            .iter()
            .filter(|c| c.chatter)
            .map(|c| c.cycle)
            .collect();
        let rate = cycles
            .iter()
            .map(|c| c.p99_tension_rate_n_per_ms)
            .fold(0.0, Real::max);
        let flips = cycles
            .iter()
            .map(|c| c.f_hat_flip_fraction)
            .fold(0.0, Real::max);
        let warning = (!flagged.is_empty()).then(|| {
            let advice = if accel_filter_time > 0.0 {
                format!(
                    "controller.accel_filter_time is {} s; try a longer one",
                    cdpr_core::math::Short(accel_filter_time)
                )
            } else {
                "set controller.accel_filter_time = 0.005 (s) to low-pass e_ddot".into()
            };
            format!(
                "the controller chatters in {} of {} cycles (p99 tension rate {:.1} N/ms, limit {CHATTER_TENSION_RATE_N_PER_MS}; f_hat reverses in {:.0}% of samples, limit {:.0}%): {advice}",
                flagged.len(),
                cycles.len(),
                rate,
                100.0 * flips,
                100.0 * CHATTER_FLIP_FRACTION
            )
        });
        Self {
            cycles: flagged,
            p99_tension_rate_n_per_ms: rate,
            f_hat_flip_fraction: flips,
            warning,
        }
    }
}
