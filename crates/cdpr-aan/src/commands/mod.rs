//! One module per group of commands.

pub mod design;
pub mod hardware;
pub mod model;
pub mod safety;
pub mod sim;

use anyhow::{Result, bail};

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
