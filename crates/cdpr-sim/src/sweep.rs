//! Parameter sweeps: any numeric scenario key over a grid, optionally with both laws.

use crate::batch::run_batch;
use crate::metrics::CycleMetrics;
use crate::run::RunOptions;
use crate::scenario::LawName;
use crate::{Scenario, SimError};
use serde::Serialize;

/// `KEY=START:STOP:COUNT`, e.g. `subject.ability=0:1:11`.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamRange {
    /// Dotted scenario key.
    pub key: String,
    /// First value.
    pub start: f64,
    /// Last value.
    pub stop: f64,
    /// Number of values (>= 1).
    pub count: usize,
}

impl ParamRange {
    /// Parses `KEY=START:STOP:COUNT`.
    pub fn parse(s: &str) -> Result<Self, SimError> {
        let bad = |m: &str| SimError::Config {
            field: s.to_string(),
            message: format!("is not KEY=START:STOP:COUNT ({m})"),
        };
        let (key, range) = s.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let parts: Vec<&str> = range.split(':').collect();
        if parts.len() != 3 {
            return Err(bad("expected three numbers separated by `:`"));
        }
        let num = |p: &str| {
            p.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("`{p}` is not a finite number")))
        };
        let count: usize = parts[2]
            .trim()
            .parse()
            .map_err(|_| bad("COUNT must be a whole number"))?;
        if count == 0 {
            return Err(bad("COUNT must be at least 1"));
        }
        Ok(Self {
            key: key.trim().to_string(),
            start: num(parts[0])?,
            stop: num(parts[1])?,
            count,
        })
    }

    /// The values, evenly spaced.
    pub fn values(&self) -> Vec<f64> {
        if self.count == 1 {
            return vec![self.start];
        }
        (0..self.count)
            .map(|i| self.start + (self.stop - self.start) * i as f64 / (self.count - 1) as f64)
            .collect()
    }
}

/// One grid point's result.
#[derive(Clone, Debug, Serialize)]
pub struct SweepPoint {
    /// `(key, value)` of every swept parameter.
    pub values: Vec<(String, f64)>,
    /// Control law of this run.
    pub law: String,
    /// Last-cycle metrics, or why the run failed.
    pub result: Result<CycleMetrics, String>,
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
                vals.push((p.key.clone(), v));
                next.push((vals, s.with_value(&p.key, v)?));
            }
        }
        points = next;
    }
    if compare_law {
        points = points
            .into_iter()
            .flat_map(|(vals, s)| {
                [LawName::Aan, LawName::Pd].map(|law| {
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
        .map(|((values, s), r)| {
            let law = s.controller.config().law.name().to_string();
            let result = match r {
                Err(e) => Err(e.to_string()),
                Ok(sum) if !sum.complete => Err(sum.error.unwrap_or_else(|| "incomplete".into())),
                Ok(sum) if sum.supervisor.final_state == "holding" => Err(format!(
                    "supervisor holding ({})",
                    sum.supervisor.reason.unwrap_or_default()
                )),
                Ok(sum) => sum
                    .last_cycle()
                    .cloned()
                    .ok_or_else(|| "no cycle".to_string()),
            };
            SweepPoint {
                values,
                law,
                result,
            }
        })
        .collect())
}

/// Number of runs a sweep makes (saturating: a product that overflows is `usize::MAX`).
pub fn size(params: &[ParamRange], compare_law: bool) -> usize {
    params
        .iter()
        .fold(1usize, |n, p| n.saturating_mul(p.count))
        .saturating_mul(if compare_law { 2 } else { 1 })
}
