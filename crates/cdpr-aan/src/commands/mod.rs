//! One module per group of commands.

pub mod benchmark;
mod benchmark_tuned;
pub mod calibrate;
pub mod db;
pub mod design;
pub mod export;
pub mod hardware;
pub mod key;
pub mod model;
pub mod patients;
pub mod progress;
pub mod reproduce;
pub mod safety;
pub mod scenario;
pub mod seeds;
pub mod session;
pub mod sim;
pub mod study;

use anyhow::{Result, bail};

/// Most runs one study may make (`cdpr_sim::batch::MAX_RUNS`).
pub use cdpr_sim::batch::MAX_RUNS;

/// Worker threads for `--jobs`: default every core; at most 4 per core.
pub fn jobs(asked: Option<usize>) -> Result<usize> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match asked {
        None => Ok(cores),
        Some(0) => bail!("--jobs 0 is invalid: expected at least 1 thread"),
        Some(n) if n > 4 * cores => {
            bail!(
                "--jobs {n} is invalid: at most {} threads (4 per core, {cores} cores)",
                4 * cores
            )
        }
        Some(n) => Ok(n),
    }
}

/// Parses `A,B,C` into three finite numbers; `what` names the option in errors.
pub fn parse_triple(s: &str, what: &str) -> Result<[f64; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("{what} `{s}` must be three comma-separated numbers, e.g. 0.1,0.5,0");
    }
    let mut out = [0.0; 3];
    for (i, p) in parts.iter().enumerate() {
        out[i] = match p.parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => bail!("{what} `{s}`: `{p}` is not a finite number"),
        };
    }
    Ok(out)
}
