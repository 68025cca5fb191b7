//! The rows of report.md for the paper's claims beyond [`cdpr_sim::paper`]'s table: Table 1
//! and the network's setup, Remark 1 (the stiffness of the dead-zone term, with a figure),
//! Remark 4 (the substitute psi_1 checked numerically), Remark 5 (the a priori bound against
//! what the cables can give; whether Proj acted), sim1 cycle by cycle, Fig. 15's ratio cycle
//! by cycle, and Remark 2 in sim1. Each row is a number measured from the runs (or computed
//! from the gains the runs used) and a verdict judged by one of the thresholds named here.

use crate::plot::Chart;
use anyhow::Result;
use cdpr_core::controller::{Controller, ControllerConfig};
use cdpr_core::math::Real;
use cdpr_sim::metrics::DEAD_ZONE_M;
use cdpr_sim::paper::{self, Reproduction};
use cdpr_sim::sweep::ParamRange;
use std::path::Path;

/// Remark 1 calls `K_p tanh(gamma e^3)` quasi-linear between the dead zone and saturation:
/// judged to hold when its local stiffness there stays within this factor (largest over
/// smallest).
pub const QUASI_LINEAR_FACTOR: Real = 2.0;

/// Where `tanh` is said to saturate (Remark 1's "until reaching the saturation level").
pub const SATURATION_LEVEL: Real = 0.95;

/// Remark 4's substitute must stay below the paper's psi_1 (V >= psi_1 >= substitute) for
/// |h| up to this (the largest |h| checked).
pub const REMARK4_H_MAX: Real = 10.0;

/// An inverse of Remark 4 is right when it returns |h| to this relative error.
pub const INVERSE_TOLERANCE: Real = 1e-9;

/// Remark 2 in sim1: displaced anchors are judged harmless when the last-cycle RMS error stays
/// inside the dead-zone tunnel and within this share of the exact model's.
pub const REMARK2_SHIFT: Real = 0.1;

/// Remark 2 in sim1: the anchors of the controller's model displaced by 0 to 4 cm.
pub const REMARK2_SIM1_RANGE: &str = "faults.anchor_error=0:0.04:5";

/// Grid cells per axis of Remark 5's controller-feasible share (as `cdpr-aan workspace`).
pub const FEASIBLE_RESOLUTION: usize = 100;

/// Table 1 and the network's setup (Section 4), as the paper prints them: (name, value).
pub const TABLE_1: [(&str, &[Real]); 12] = [
    ("m (kg)", &[6.0]),
    ("I (kg m^2)", &[0.05]),
    ("g (m/s^2)", &[9.81]),
    ("F_d", &[0.5, 0.5, 0.5]),
    ("eta", &[0.4]),
    ("gamma", &[120.0]),
    ("K_p", &[50.0, 50.0, 0.2]),
    ("K_d", &[150.0, 150.0, 1.0]),
    ("Gamma", &[12.0]),
    ("L (neurons)", &[9.0]),
    ("p (width)", &[50.0]),
    ("mu range", &[-7.0, 7.0]),
];

/// What the recorders saw over every sample of sim1, sim2 and sim3.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunPeaks {
    /// Largest `|W|_F` of any sample or cycle end.
    pub max_w_norm: Real,
    /// Largest `|tau0|` per axis (N, N, N m) of any sample.
    pub max_tau0: [Real; 3],
}

/// `v` to 4 significant digits, in its short form.
fn f4(v: Real) -> String {
    crate::tables::sig4(v)
}

/// The local stiffness `d/de K tanh(gamma e^3)` (N/m for the position axes).
pub fn stiffness(k: Real, gamma: Real, e: Real) -> Real {
    let t = (gamma * e.powi(3)).tanh();
    k * 3.0 * gamma * e * e * (1.0 - t * t)
}

/// Where `tanh(gamma e^3)` reaches [`SATURATION_LEVEL`].
pub fn saturation_error(gamma: Real) -> Real {
    (SATURATION_LEVEL.atanh() / gamma).cbrt()
}

/// The error of the largest stiffness (golden-section search on (0, 2 e_sat)).
fn peak_error(k: Real, gamma: Real) -> Real {
    let (mut a, mut b) = (1e-6, 2.0 * saturation_error(gamma));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if stiffness(k, gamma, c) > stiffness(k, gamma, d) {
            b = d;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}

/// Remark 1's figure: the local stiffness of the AAN position term against the error, the
/// linear PD's beside it, the dead-zone edge and saturation marked.
pub fn figures(out: &Path) -> Result<()> {
    let c = ControllerConfig::paper();
    let (kp, gamma) = (c.kp.x, c.gamma);
    let aan: Vec<(f64, f64)> = (0..=400)
        .map(|i| {
            let e = 0.35 * i as f64 / 400.0;
            (e, stiffness(kp, gamma, e))
        })
        .collect();
    Chart::new(
        &format!(
            "Remark 1: local stiffness of K_p tanh(gamma e^3) (K_p = {kp}, gamma = {gamma}) against the linear PD's"
        ),
        "position error e (m)",
        "stiffness d(force)/de (N/m)",
    )
    .line("AAN (10): d/de K_p tanh(gamma e^3)", aan)
    .hline(format!("PD-type (23): K_p = {kp} N/m"), kp)
    .y_from_zero()
    .save(out, "remark1_stiffness")
}

/// Every row, as lines of the report's table `| claim | who | measured | verdict |`.
pub fn rows(r: &Reproduction, peaks: &RunPeaks) -> String {
    [
        table1_row(),
        remark1_row(r),
        remark4_row(),
        remark5_row(peaks),
        sim1_by_cycle(r),
        fig15_by_cycle(r),
        remark2_sim1(),
    ]
    .iter()
    .map(|row| escaped(row))
    .collect()
}

/// A row `| a | b | c | d |` with the bars inside its cells (`|W|`, `|h|^3`) escaped, so
/// that Markdown keeps four cells: the cells are separated by ` | `, which no cell holds.
fn escaped(row: &str) -> String {
    let inner = row
        .trim_end()
        .strip_prefix("| ")
        .and_then(|r| r.strip_suffix(" |"))
        .unwrap_or(row);
    let cells: Vec<String> = inner.split(" | ").map(|c| c.replace('|', "\\|")).collect();
    format!("| {} |\n", cells.join(" | "))
}

fn table1_row() -> String {
    let mut used: Vec<(&str, Vec<Real>)> = Vec::new();
    let mut problems = Vec::new();
    for name in paper::SCENARIOS {
        let Some(sc) = cdpr_sim::Scenario::builtin(name) else {
            problems.push(format!("no scenario {name}"));
            continue;
        };
        let c = sc.controller.config();
        let robot = match cdpr_sim::run::robot_file(&sc) {
            Ok(r) => r,
            Err(e) => {
                problems.push(format!("{name}: {e}"));
                continue;
            }
        };
        let centres = c.centres();
        let values: [Vec<Real>; 12] = [
            vec![robot.mass],
            vec![robot.inertia],
            vec![robot.gravity],
            robot.viscous_friction.iter().copied().collect(),
            vec![c.eta],
            vec![c.gamma],
            c.kp.iter().copied().collect(),
            c.kd.iter().copied().collect(),
            vec![c.adaptation_gain],
            vec![c.neurons as Real],
            vec![c.width],
            vec![
                centres.iter().copied().fold(Real::INFINITY, Real::min),
                centres.iter().copied().fold(Real::NEG_INFINITY, Real::max),
            ],
        ];
        // the centres evenly spaced
        let even = centres
            .windows(3)
            .all(|w| ((w[2] - w[1]) - (w[1] - w[0])).abs() <= 1e-12 * (1.0 + w[1].abs()));
        if !even {
            problems.push(format!("{name}: the centres are not evenly spaced"));
        }
        for ((what, paper_value), v) in TABLE_1.iter().zip(values) {
            if v.as_slice() != *paper_value {
                problems.push(format!(
                    "{name}: {what} = {v:?}, the paper's {paper_value:?}"
                ));
            }
            if name == "sim1" {
                used.push((*what, v));
            }
        }
    }
    let list: Vec<String> = used
        .iter()
        .map(|(n, v)| {
            let v: Vec<String> = v
                .iter()
                .map(|x| cdpr_core::math::Short(*x).to_string())
                .collect();
            if *n == "mu range" {
                format!("mu in [{}] evenly spaced", v.join(", "))
            } else if v.len() > 1 {
                format!("{n} = diag({})", v.join(", "))
            } else {
                format!("{n} = {}", v[0])
            }
        })
        .collect();
    format!(
        "| Table 1 and the network's setup (L = 9 neurons, p = 50, centres evenly spaced in [-7, 7]) | paper, Table 1 and Section 4 | the gains, model and network sim1, sim2 and sim3 ran with: {} | {} |\n",
        list.join("; "),
        if problems.is_empty() {
            format!(
                "holds: all {} entries of Table 1 and the network's L, p and mu equal the paper's in every run",
                TABLE_1.len() - 3
            )
        } else {
            format!("does not hold: {}", problems.join("; "))
        }
    )
}

fn remark1_row(r: &Reproduction) -> String {
    let c = ControllerConfig::paper();
    let (kp, gamma) = (c.kp.x, c.gamma);
    let (edge, sat) = (DEAD_ZONE_M, saturation_error(gamma));
    let peak = peak_error(kp, gamma);
    let k = |e: Real| stiffness(kp, gamma, e);
    // over [edge, sat] the stiffness rises to its peak and falls: its extremes are at the
    // ends and the peak
    let (lo, hi) = (k(edge).min(k(sat)), k(peak).max(k(edge)).max(k(sat)));
    let factor = hi / lo;
    let sag = r.sims[0]
        .cycles
        .first()
        .map_or(Real::NAN, |c| c.max_position_error_m);
    format!(
        "| Remark 1: outside the dead zone, until saturation, tanh(gamma e^3) is quasi-linear (a natural feel, unlike nonlinear gains) | paper, Remark 1 | local stiffness of K_p tanh(gamma e^3) (K_p = {kp}, gamma = {gamma}): {} N/m at the dead-zone edge e = {edge} m, {} N/m at its peak e = {} m, {} N/m at saturation (tanh = {SATURATION_LEVEL}) e = {} m and {} N/m at e = 0.30 m, against {kp} N/m for the linear PD (figure `remark1_stiffness.png`); sim1's first cycle reaches e = {} m | {} |\n",
        f4(k(edge)),
        f4(k(peak)),
        f4(peak),
        f4(k(sat)),
        f4(sat),
        f4(k(0.30)),
        f4(sag),
        if factor <= QUASI_LINEAR_FACTOR {
            format!(
                "holds: the stiffness varies by a factor {factor:.2} <= {QUASI_LINEAR_FACTOR} between the dead zone and saturation"
            )
        } else {
            format!(
                "does not hold: between the dead zone and saturation the stiffness varies by a factor {factor:.2} (> {QUASI_LINEAR_FACTOR}), rising to {:.1} times the PD's and falling to {:.2} of it by 0.30 m",
                k(peak) / kp,
                k(0.30) / kp
            )
        }
    )
}

/// A logarithm (natural or base 10: Remark 4 does not say which).
type Log = fn(Real) -> Real;

/// Remark 4's numbers: rho_1, the paper's psi_1 and the substitute.
struct Remark4 {
    rho_1: Real,
    gamma: Real,
    n: Real,
}

impl Remark4 {
    /// Table 1's, with `n` the dimension in alpha_2 (3, the robot's; or 7, that of h).
    fn paper(n: Real) -> Self {
        let c = ControllerConfig::paper();
        let m = cdpr_core::robot::CableRobot::paper();
        let lambda_m = m.mass.min(m.inertia);
        let kp = c.kp.iter().copied().fold(Real::INFINITY, Real::min);
        Self {
            rho_1: kp.min(lambda_m / 4.0).min(1.0 / c.adaptation_gain / 4.0),
            gamma: c.gamma,
            n,
        }
    }

    /// psi_1(h) = rho_1 int_0^h tanh(gamma / 2^(1/3) s^3) ds (Simpson, 2000 intervals).
    fn psi_1(&self, h: Real) -> Real {
        let f = |s: Real| (self.gamma / 2f64.cbrt() * s.powi(3)).tanh();
        let n = 2000;
        let dx = h / n as Real;
        let sum: Real = (0..=n)
            .map(|i| {
                let w = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                w * f(i as Real * dx)
            })
            .sum();
        self.rho_1 * sum * dx / 3.0
    }

    /// alpha_1 and alpha_2 with the logarithm `log`.
    fn alphas(&self, log: Log) -> (Real, Real) {
        (
            1.0 / (1.0 + log(1.0 + self.gamma.sqrt())),
            log(1.0 + self.gamma.powf(2.0 / 3.0)) / self.n.powf(1.5),
        )
    }

    /// The substitute alpha_1 log^2(1 + alpha_2 h^3).
    fn substitute(&self, log: Log, h: Real) -> Real {
        let (a1, a2) = self.alphas(log);
        a1 * log(1.0 + a2 * h.powi(3)).powi(2)
    }

    /// The smallest |h| (to 0.01) in (0, REMARK4_H_MAX] where the substitute exceeds psi_1.
    fn crossing(&self, log: Log) -> Option<Real> {
        (1..=(REMARK4_H_MAX * 100.0) as usize)
            .map(|i| i as Real / 100.0)
            .find(|&h| self.substitute(log, h) > self.psi_1(h))
    }
}

fn remark4_row() -> String {
    let m = Remark4::paper(3.0);
    let m7 = Remark4::paper(7.0);
    let (ln, lg): (Log, Log) = (Real::ln, Real::log10);
    let h0 = 1.0;
    // the printed inverse |h| = ((10 sqrt(psi / alpha_1) - 1) / alpha_2)^(1/3), read three ways
    let back = |log: Log, outer: &dyn Fn(Real) -> Real| {
        let (a1, a2) = m.alphas(log);
        let psi = m.substitute(log, h0);
        ((outer((psi / a1).sqrt()) - 1.0) / a2).cbrt()
    };
    let times_ln = back(ln, &|x| 10.0 * x);
    let power_ln = back(ln, &|x| 10f64.powf(x));
    let power_lg = back(lg, &|x| 10f64.powf(x));
    let ok = |h: Real| (h - h0).abs() <= INVERSE_TOLERANCE * h0;
    let crossings = [
        m.crossing(ln),
        m.crossing(lg),
        m7.crossing(ln),
        m7.crossing(lg),
    ];
    let at = |c: Option<Real>| {
        c.map_or(format!("nowhere up to {REMARK4_H_MAX}"), |h| {
            format!("{h:.2}")
        })
    };
    let lower_bound = crossings.iter().all(Option::is_none);
    let first = crossings
        .iter()
        .flatten()
        .copied()
        .fold(Real::INFINITY, Real::min);
    format!(
        "| Remark 4: psi_1 may be replaced by alpha_1 log^2(1 + alpha_2 |h|^3), whose inverse is |h| = ((10 sqrt(psi_1 / alpha_1) - 1) / alpha_2)^(1/3) | paper, Remark 4 | with Table 1's rho_1 = min(lambda_min(K_p), lambda_min(M)/4, lambda_min(Gamma^-1)/4) = {}: the substitute exceeds the paper's psi_1 for |h| above {} (natural log, n = 3 in alpha_2), {} (log10, n = 3), {} (natural log, n = 7, the size of h) and {} (log10, n = 7); the printed inverse at |h| = {h0} returns {} read as 10 times sqrt with ln, {} as 10^sqrt with ln, {} as 10^sqrt with log10 | {} |\n",
        cdpr_core::math::Short(m.rho_1),
        at(crossings[0]),
        at(crossings[1]),
        at(crossings[2]),
        at(crossings[3]),
        f4(times_ln),
        f4(power_ln),
        f4(power_lg),
        match (lower_bound, ok(power_lg)) {
            (true, true) => "holds: the substitute stays below psi_1 and its inverse is right read as 10^sqrt with log10".to_string(),
            (false, inverse) => format!(
                "does not hold as printed: the substitute is above psi_1 beyond |h| = {}, so V >= psi_1 does not bound V below by it there; the inverse {}",
                f2(first),
                if inverse {
                    format!("is right (to {INVERSE_TOLERANCE}) only read as 10^sqrt(...) with log10")
                } else {
                    "is wrong however it is read".into()
                }
            ),
            (true, false) => "does not hold: the printed inverse is wrong however it is read".into(),
        }
    )
}

fn remark5_row(peaks: &RunPeaks) -> String {
    let c = ControllerConfig::paper();
    let bound = Controller::new(c.clone())
        .ok()
        .and_then(|k| k.command_bound());
    let Some(bound) = bound else {
        return "| Remark 5: the controller (9), (10) gives an a priori bounded command | paper, Remark 5 | could not compute the bound | unchecked |\n".into();
    };
    let robot = cdpr_core::robot::CableRobot::paper();
    let spec = cdpr_sim::workspace::MapSpec::frame(&robot, FEASIBLE_RESOLUTION, vec![0.0], bound);
    let map = cdpr_sim::workspace::map(&robot, &spec);
    let cells = map.feasible_scale.len().max(1) as Real;
    let share = map
        .feasible_scale
        .iter()
        .filter(|v| **v >= 1.0 - 1e-12)
        .count() as Real
        / cells;
    let best = map
        .feasible_scale
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, Real::max);
    let onset = c.w_max / (1.0 + c.epsilon).sqrt();
    let acted = peaks.max_w_norm > onset;
    let [tx, ty, tz] = peaks.max_tau0;
    format!(
        "| Remark 5: the controller (9), (10) gives an a priori bounded command, so gains can be chosen within the actuators' limits; Proj keeps W bounded | paper, Remark 5 and eq. (12) | bound K_p + K_d + W_max max|sigma| = ({}, {}, {}) N, N, N m per axis (`Controller::command_bound`); controller-feasible share of the frame ({n} x {n} cells, phi = 0, tau in [{}, {}] N) {:.1}%, at best {:.1}% of the box held at any cell; the runs commanded at most |tau0| = ({}, {}, {}); Proj acts above |W| = W_max / sqrt(1 + epsilon) = {}, the runs' largest |W| was {} | {} |\n",
        f4(bound.x),
        f4(bound.y),
        f4(bound.z),
        robot.tension_min,
        robot.tension_max,
        100.0 * share,
        100.0 * best,
        f4(tx),
        f4(ty),
        f4(tz),
        f4(onset),
        f4(peaks.max_w_norm),
        match (share > 0.0, acted) {
            (true, _) =>
                "holds: the cables can apply the whole bound somewhere in the frame".to_string(),
            (false, false) => format!(
                "bounded, but not within these actuators: no cell can apply the bound ({:.1}% at best), so the bound cannot guide the choice of gains here; Proj never acted ({} < {})",
                100.0 * best,
                f4(peaks.max_w_norm),
                f4(onset)
            ),
            (false, true) => format!(
                "bounded, but not within these actuators: no cell can apply the bound ({:.1}% at best); Proj acted (|W| reached {})",
                100.0 * best,
                f4(peaks.max_w_norm)
            ),
        },
        n = FEASIBLE_RESOLUTION
    )
}

fn sim1_by_cycle(r: &Reproduction) -> String {
    let s1 = &r.sims[0];
    let rms: Vec<Real> = s1.cycles.iter().map(|c| c.rms_position_error_m).collect();
    // the first cycle from which every cycle's RMS error is inside the tunnel
    let from = rms
        .iter()
        .rposition(|e| !(*e < DEAD_ZONE_M))
        .map_or(1, |i| i + 2);
    let n = rms.len();
    let list: Vec<String> = rms.iter().map(|e| format!("{e:.4}")).collect();
    let w: Vec<Real> = s1.cycles.iter().map(|c| c.final_w_hat_norm).collect();
    let share = |c: &cdpr_sim::metrics::CycleMetrics| {
        if c.effort_integral > 0.0 {
            100.0 * c.nn_effort_integral / c.effort_integral
        } else {
            Real::NAN
        }
    };
    let first_share = s1.cycles.first().map_or(Real::NAN, share);
    let at_entry = s1
        .cycles
        .get(from.saturating_sub(1))
        .map_or(Real::NAN, share);
    let w_entry = w.get(from.saturating_sub(2)).copied().unwrap_or(0.0);
    format!(
        "| sim1 cycle by cycle: the error comes mainly from the dead zone | paper, Figs. 5-6 (the last cycle) | RMS e_p cycle by cycle {} m; inside the {DEAD_ZONE_M} m tunnel from cycle {from} of {n} on; meanwhile the network's share of the effort rose from {first_share:.1}% (cycle 1) to {at_entry:.1}% (cycle {from}) and |W| to {} at the end of cycle {} | {} |\n",
        list.join(" / "),
        f4(w_entry),
        from.saturating_sub(1),
        if from > n {
            "does not hold: no cycle ends inside the tunnel".to_string()
        } else if from == 1 {
            "holds in every cycle".to_string()
        } else {
            format!(
                "holds from cycle {from} of {n} only (the paper shows the last): in cycles 1 to {} the error is outside the tunnel, the network's learning lag (it learns gravity slowly at Gamma = 12), not the dead zone",
                from - 1
            )
        }
    )
}

fn fig15_by_cycle(r: &Reproduction) -> String {
    let (s2, s3) = (&r.sims[1], &r.sims[2]);
    let period = cdpr_sim::Scenario::builtin("sim2")
        .and_then(|s| s.trajectory().ok())
        .map_or(3.0, |t| t.period());
    let ratios: Vec<Real> = s2
        .cycles
        .iter()
        .zip(&s3.cycles)
        .map(|(a, p)| p.effort_integral / a.effort_integral)
        .collect();
    let sum =
        |s: &cdpr_sim::run::RunSummary| s.cycles.iter().map(|c| c.effort_integral).sum::<Real>();
    let whole = sum(s3) / sum(s2);
    let (lo, hi) = (
        paper::PAPER_EFFORT_RATIO / paper::EFFORT_RATIO_FACTOR,
        paper::PAPER_EFFORT_RATIO * paper::EFFORT_RATIO_FACTOR,
    );
    let sized: Vec<String> = ratios
        .iter()
        .enumerate()
        .filter(|(_, r)| (lo..=hi).contains(*r))
        .map(|(i, _)| (i + 1).to_string())
        .collect();
    let list: Vec<String> = ratios
        .iter()
        .enumerate()
        .map(|(i, r)| format!("{} in cycle {}", f2(*r), i + 1))
        .collect();
    let mean = |s: &cdpr_sim::run::RunSummary| {
        s.last_cycle()
            .map_or(Real::NAN, |c| c.effort_integral / period)
    };
    let direction = ratios.iter().all(|r| *r > 1.0) && whole > 1.0;
    format!(
        "| Fig. 15 cycle by cycle: PD-type over AAN effort, 230% higher (ratio {}) | paper, Fig. 15 (one cycle) | ratio {}; {} over the whole run; last cycle's mean |tau0| PD {} N, AAN {} N | {} |\n",
        paper::PAPER_EFFORT_RATIO,
        list.join(", "),
        f2(whole),
        f4(mean(s3)),
        f4(mean(s2)),
        if !direction {
            "does not hold: in some cycle the PD-type law spends less".to_string()
        } else {
            format!(
                "direction holds in every cycle; the size is the paper's (within a factor {} of {}) in {}: the ratio depends on the cycle shown, and both signals are small",
                paper::EFFORT_RATIO_FACTOR,
                paper::PAPER_EFFORT_RATIO,
                if sized.is_empty() {
                    "no cycle".to_string()
                } else {
                    format!("cycle(s) {} only", sized.join(", "))
                }
            )
        }
    )
}

fn f2(v: Real) -> String {
    format!("{v:.2}")
}

fn remark2_sim1() -> String {
    let claim = "| Remark 2 in sim1: an estimated Jacobian J_hat can replace the exact one, where the robot carries the weight | paper, Remark 2 |";
    let run = || -> Result<Vec<cdpr_sim::sweep::SweepPoint>, String> {
        let base = cdpr_sim::Scenario::builtin("sim1").ok_or("no scenario sim1")?;
        let params = [ParamRange::parse(REMARK2_SIM1_RANGE).map_err(|e| e.to_string())?];
        let options = cdpr_sim::run::RunOptions::default();
        cdpr_sim::sweep::sweep(&base, &params, false, &options, &|| {}).map_err(|e| e.to_string())
    };
    let points = match run() {
        Ok(p) => p,
        Err(e) => return format!("{claim} could not run: {e} | unchecked |\n"),
    };
    let rms: Vec<(Real, Option<Real>)> = points
        .iter()
        .map(|p| {
            (
                p.values[0].1,
                p.result.as_ref().ok().map(|m| m.rms_position_error_m),
            )
        })
        .collect();
    let exact = rms.first().and_then(|r| r.1).unwrap_or(Real::NAN);
    let text: Vec<String> = rms
        .iter()
        .map(|(v, e)| {
            format!(
                "{} cm: {}",
                cdpr_core::math::Short((v * 100.0 * 1e6).round() / 1e6),
                e.map_or("failed".into(), |e| format!("{e:.4} m"))
            )
        })
        .collect();
    let worst = rms
        .iter()
        .map(|(_, e)| e.map_or(Real::INFINITY, |e| (e - exact).abs() / exact))
        .fold(0.0, Real::max);
    let inside = rms.iter().all(|(_, e)| e.is_some_and(|e| e <= DEAD_ZONE_M));
    format!(
        "{claim} sim1 ({} cycles, the robot carrying the weight and the subject's 10% against it) with every anchor of the controller's model displaced (`faults.anchor_error`, one seeded draw of directions): last-cycle RMS e_p {} | {} |\n",
        points
            .first()
            .and_then(|p| p.result.as_ref().ok())
            .map_or(0, |m| m.cycle),
        text.join(", "),
        if inside && worst <= REMARK2_SHIFT {
            format!(
                "holds here: inside the tunnel, within {:.1}% of the exact model's at every displacement (threshold {:.0}%)",
                100.0 * worst,
                100.0 * REMARK2_SHIFT
            )
        } else if inside {
            format!(
                "holds for the tunnel only: the error moves by {:.1}% (> {:.0}%)",
                100.0 * worst,
                100.0 * REMARK2_SHIFT
            )
        } else {
            "does not hold: the error leaves the tunnel".to_string()
        }
    )
}
