//! Parameter sweeps: any numeric scenario key, one component of a vector key, or a factor
//! on either, over a grid of linear or log-spaced values, optionally with both laws.

use crate::batch::run_batch;
use crate::metrics::{Convergence, CycleMetrics};
use crate::run::{RunOptions, RunSummary};
use crate::{Scenario, SimError};
use cdpr_core::controller::ControlLaw;
use cdpr_core::supervisor::FaultReason;
use serde::Serialize;

pub use crate::scenario::Operation;

/// One axis of a sweep: `KEY=RANGE` sets the key, `KEY[i]=RANGE` one component of a vector
/// key, `KEY*=RANGE` scales it. `RANGE` is `START:STOP:COUNT` (evenly spaced) or
/// `log:START:STOP:COUNT` (log-spaced, both ends > 0). E.g. `subject.ability=0:1:11`,
/// `controller.kp[0]=10:200:11`, `controller.kp*=0.5:2:4`, `controller.gamma=log:60:480:4`.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamRange {
    /// Dotted scenario key, without a component index.
    pub key: String,
    /// The component of a vector key, from 0.
    pub index: Option<usize>,
    /// Set or scale.
    pub operation: Operation,
    /// First value.
    pub start: f64,
    /// Last value.
    pub stop: f64,
    /// Number of values (>= 1).
    pub count: usize,
    /// Log-spaced values.
    pub log: bool,
}

impl ParamRange {
    /// Parses `KEY=RANGE`, `KEY[i]=RANGE` or `KEY*=RANGE` (see [`ParamRange`]).
    pub fn parse(s: &str) -> Result<Self, SimError> {
        let bad = |m: &str| SimError::Config {
            field: s.chars().take(80).collect(),
            message: format!("is not KEY=START:STOP:COUNT, KEY[i]=... or KEY*=... ({m})"),
        };
        let (left, range) = s.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let (left, operation) = match left.strip_suffix('*') {
            Some(k) => (k, Operation::Scale),
            None => (left, Operation::Set),
        };
        let left = left.trim();
        let (key, index) = match left.strip_suffix(']').and_then(|l| l.split_once('[')) {
            Some((k, i)) => (
                k,
                Some(
                    i.trim()
                        .parse::<usize>()
                        .map_err(|_| bad("the component index must be a whole number, from 0"))?,
                ),
            ),
            None => (left, None),
        };
        let (log, range) = match range.trim().strip_prefix("log:") {
            Some(r) => (true, r),
            None => (false, range),
        };
        let parts: Vec<&str> = range.split(':').collect();
        if parts.len() != 3 {
            return Err(bad("expected three numbers separated by `:`"));
        }
        let num = |p: &str| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    bad(&format!(
                        "`{}` is not a finite number",
                        p.chars().take(30).collect::<String>()
                    ))
                })
        };
        let count: usize = parts[2]
            .trim()
            .parse()
            .map_err(|_| bad("COUNT must be a whole number"))?;
        if count == 0 {
            return Err(bad("COUNT must be at least 1"));
        }
        let (start, stop) = (num(parts[0])?, num(parts[1])?);
        if log && !(start > 0.0 && stop > 0.0) {
            return Err(bad("a log range needs START > 0 and STOP > 0"));
        }
        Ok(Self {
            key: key.trim().to_string(),
            index,
            operation,
            start,
            stop,
            count,
            log,
        })
    }

    /// How the axis is named in tables: `controller.kp[0]`, `controller.kp*` (a factor).
    pub fn label(&self) -> String {
        let mut l = self.key.clone();
        if let Some(i) = self.index {
            l.push_str(&format!("[{i}]"));
        }
        if self.operation == Operation::Scale {
            l.push('*');
        }
        l
    }

    /// How the axis is named on a figure: the label, or `factor on KEY` for a scale.
    pub fn axis_title(&self) -> String {
        match self.operation {
            Operation::Scale => format!("factor on {}", self.key),
            Operation::Set => self.label(),
        }
    }

    /// The values, evenly (or log-) spaced, rounded to 12 significant digits so that
    /// `0:1:6` gives `0.6`, not `0.6000000000000001`.
    pub fn values(&self) -> Vec<f64> {
        if self.count == 1 {
            return vec![self.start];
        }
        let round = |v: f64| {
            if v == 0.0 || !v.is_finite() {
                return v;
            }
            let digits = 11 - v.abs().log10().floor() as i32;
            let scale = 10f64.powi(digits.clamp(-300, 300));
            let r = (v * scale).round() / scale;
            if r.is_finite() { r } else { v }
        };
        // the ends exactly as given (a log range's exp(ln(stop)) need not be stop)
        let last = self.count - 1;
        (0..self.count)
            .map(|i| {
                if i == 0 || i == last {
                    return if i == 0 { self.start } else { self.stop };
                }
                let f = i as f64 / last as f64;
                if self.log {
                    (self.start.ln() + (self.stop.ln() - self.start.ln()) * f).exp()
                } else {
                    self.start + (self.stop - self.start) * f
                }
            })
            .map(round)
            .collect()
    }

    /// `base` with this axis at `value`.
    pub fn apply(&self, base: &Scenario, value: f64) -> Result<Scenario, SimError> {
        base.with_param(&self.key, self.index, self.operation, value)
    }
}

/// One grid point's result.
#[derive(Clone, Debug, Serialize)]
pub struct SweepPoint {
    /// `(key, value)` of every swept parameter.
    pub values: Vec<(String, f64)>,
    /// Control law of this run.
    pub law: ControlLaw,
    /// Last-cycle metrics, or why the run failed.
    pub result: Result<CycleMetrics, String>,
    /// Cycles to converge and the asymptotic error (default for a failed run).
    pub convergence: Convergence,
}

/// A grid point: the `(key, value)` pairs and the scenario they make.
pub type GridPoint = (Vec<(String, f64)>, Scenario);

/// Builds the grid of scenarios (cartesian product; both laws when `compare_law`).
/// Fails before any run if a key does not exist or a value is invalid.
pub fn grid(
    base: &Scenario,
    params: &[ParamRange],
    compare_law: bool,
) -> Result<Vec<GridPoint>, SimError> {
    let mut points: Vec<GridPoint> = vec![(Vec::new(), base.clone())];
    for p in params {
        let mut next = Vec::new();
        for (vals, s) in &points {
            for v in p.values() {
                let mut vals = vals.clone();
                vals.push((p.label(), v));
                next.push((vals, p.apply(s, v)?));
            }
        }
        points = next;
    }
    if compare_law {
        points = points
            .into_iter()
            .flat_map(|(vals, s)| {
                [ControlLaw::Aan, ControlLaw::Pd].map(|law| {
                    let mut s = s.clone();
                    s.controller.law = law;
                    (vals.clone(), s)
                })
            })
            .collect();
    }
    Ok(points)
}

/// Runs the grid in parallel. A failed run (error, incomplete, or supervisor holding) is
/// recorded with its reason and the sweep goes on.
pub fn sweep(
    base: &Scenario,
    params: &[ParamRange],
    compare_law: bool,
    options: &RunOptions,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<SweepPoint>, SimError> {
    let points = grid(base, params, compare_law)?;
    let scenarios: Vec<Scenario> = points.iter().map(|(_, s)| s.clone()).collect();
    let results = run_batch(&scenarios, options, done);
    Ok(points
        .into_iter()
        .zip(results)
        .map(|(p, r)| point(p, r))
        .collect())
}

/// The result of one grid point's run: a failed run (error, incomplete, or supervisor
/// holding) is recorded with its reason.
pub fn point((values, s): GridPoint, r: Result<RunSummary, SimError>) -> SweepPoint {
    let law = s.controller.law;
    let convergence = r
        .as_ref()
        .map(|sum| sum.convergence.clone())
        .unwrap_or_default();
    let result = match r {
        Err(e) => Err(e.to_string()),
        Ok(sum) if !sum.complete => Err(sum.error.unwrap_or_else(|| "incomplete".into())),
        // the trip's phrase says whether the body was held or fell, and how far it moved
        Ok(sum) if sum.supervisor.holding() => {
            Err(sum.supervisor.trip_phrase().unwrap_or_else(|| {
                format!(
                    "supervisor holding ({})",
                    sum.supervisor.reason.map_or("", FaultReason::name)
                )
            }))
        }
        Ok(sum) => sum
            .last_cycle()
            .cloned()
            .ok_or_else(|| "no cycle".to_string()),
    };
    SweepPoint {
        values,
        law,
        result,
        convergence,
    }
}

/// Number of runs a sweep makes (saturating: a product that overflows is `usize::MAX`).
pub fn size(params: &[ParamRange], compare_law: bool) -> usize {
    params
        .iter()
        .fold(1usize, |n, p| n.saturating_mul(p.count))
        .saturating_mul(if compare_law { 2 } else { 1 })
}
