//! `simulate ... --seeds A:B`: what the seeds of one scenario say together, the warnings they
//! share in one line each and their headline metrics across seeds (mean, standard deviation,
//! least, greatest), printed and written to `<out>/<name>-seeds-summary.csv`.

use cdpr_sim::run::RunSummary;
use std::fmt::Write;

/// A metric of a run: its value, if the run has it.
pub type Headline = fn(&RunSummary) -> Option<f64>;

/// The headline metrics of a run across seeds: (name, what of the last cycle it is).
pub const HEADLINE: [(&str, Headline); 8] = [
    ("rms_position_error_m", |s| {
        s.last_cycle().map(|c| c.rms_position_error_m)
    }),
    ("max_position_error_m", |s| {
        s.last_cycle().map(|c| c.max_position_error_m)
    }),
    ("max_orientation_error_rad", |s| {
        s.last_cycle().map(|c| c.max_orientation_error_rad)
    }),
    ("effort_integral", |s| {
        s.last_cycle().map(|c| c.effort_integral)
    }),
    ("nn_effort_integral", |s| {
        s.last_cycle().map(|c| c.nn_effort_integral)
    }),
    ("final_w_hat_norm", |s| {
        s.last_cycle().map(|c| c.final_w_hat_norm)
    }),
    ("p99_tension_rate_n_per_ms", |s| {
        s.last_cycle().map(|c| c.p99_tension_rate_n_per_ms)
    }),
    ("cycles_to_converge", |s| {
        s.convergence.cycles_to_converge.map(f64::from)
    }),
];

/// Seeds as short ranges: `1-37, 39, 41-100`.
pub fn ranges(seeds: &[u64]) -> String {
    let mut sorted = seeds.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i;
        while j + 1 < sorted.len() && sorted[j + 1] == sorted[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            sorted[i].to_string()
        } else {
            format!("{}-{}", sorted[i], sorted[j])
        });
        i = j + 1;
    }
    parts.join(", ")
}

/// A text cut into its words and its numbers (`12`, `7.1`): the words are the key two
/// warnings share when only their numbers differ.
fn split_numbers(text: &str) -> (Vec<String>, Vec<String>) {
    let (mut words, mut numbers) = (vec![String::new()], Vec::new());
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        if c.is_ascii_digit() {
            let mut n = c.to_string();
            while let Some(&d) = chars.peek() {
                let dot_then_digit = d == '.' && {
                    let mut ahead = chars.clone();
                    ahead.next();
                    ahead.peek().is_some_and(char::is_ascii_digit)
                };
                if d.is_ascii_digit() || dot_then_digit {
                    n.push(d);
                    chars.next();
                } else {
                    break;
                }
            }
            numbers.push(n);
            words.push(String::new());
        } else if let Some(w) = words.last_mut() {
            w.push(c);
        }
    }
    (words, numbers)
}

/// One line per distinct warning of the seeds `(seed, warning)`: how many seeds, which, and
/// the warning with each number that differs between them given as its range.
pub fn warning_lines(name: &str, total: usize, warnings: &[(u64, String)]) -> Vec<String> {
    // groups in the order of their first seed: the words, the seeds, each seed's numbers
    type Group = (Vec<String>, Vec<u64>, Vec<Vec<String>>);
    let mut groups: Vec<Group> = Vec::new();
    for (seed, w) in warnings {
        let (words, numbers) = split_numbers(w);
        match groups.iter_mut().find(|g| g.0 == words) {
            Some(g) => {
                g.1.push(*seed);
                g.2.push(numbers);
            }
            None => groups.push((words, vec![*seed], vec![numbers])),
        }
    }
    groups
        .into_iter()
        .map(|(words, seeds, numbers)| {
            let mut text = String::new();
            for (k, w) in words.iter().enumerate() {
                text.push_str(w);
                let values: Vec<&String> = numbers.iter().filter_map(|n| n.get(k)).collect();
                if values.is_empty() {
                    continue;
                }
                let parsed = |v: &&String| v.parse::<f64>().unwrap_or(f64::NAN);
                let lo = values
                    .iter()
                    .copied()
                    .min_by(|a, b| parsed(a).total_cmp(&parsed(b)));
                let hi = values
                    .iter()
                    .copied()
                    .max_by(|a, b| parsed(a).total_cmp(&parsed(b)));
                match (lo, hi) {
                    (Some(lo), Some(hi)) if lo != hi => {
                        let _ = write!(text, "{lo} to {hi}");
                    }
                    (Some(v), _) => text.push_str(v),
                    _ => {}
                }
            }
            format!(
                "warning: {name}, {} of {total} seeds ({}): {text}",
                seeds.len(),
                ranges(&seeds)
            )
        })
        .collect()
}

/// Mean, standard deviation (n - 1), least and greatest of `values`, and how many.
pub fn stats(values: &[f64]) -> (f64, f64, f64, f64, usize) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, f64::NAN, f64::NAN, 0);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let std = if n > 1 {
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (mean, std, lo, hi, n)
}

/// The summary across the seeds' runs: the CSV `metric,mean,std,min,max,seeds` and the
/// lines printed.
pub fn summary(name: &str, runs: &[&RunSummary]) -> (String, Vec<String>) {
    let short = crate::tables::sig4;
    let mut csv = String::from("metric,mean,std,min,max,seeds\n");
    let mut lines = vec![format!(
        "{name} across {} seeds (last cycle): mean, standard deviation, min, max",
        runs.len()
    )];
    for (metric, get) in HEADLINE {
        let values: Vec<f64> = runs
            .iter()
            .filter_map(|s| get(s))
            .filter(|v| v.is_finite())
            .collect();
        let (mean, std, lo, hi, n) = stats(&values);
        let _ = writeln!(csv, "{metric},{mean},{std},{lo},{hi},{n}");
        lines.push(if n == 0 {
            format!("  {metric:<26} none of the seeds")
        } else {
            format!(
                "  {metric:<26} {:>10} {:>10} {:>10} {:>10}{}",
                short(mean),
                short(std),
                short(lo),
                short(hi),
                if n < runs.len() {
                    format!("  ({n} of {} seeds)", runs.len())
                } else {
                    String::new()
                }
            )
        });
    }
    (csv, lines)
}

/// After a batch: for each scenario run with seeds (`(scenario, seed)` of each run, `None`
/// for a run without), its warnings in one line each (standard error) and its summary across
/// the seeds that ran (standard output), written to `<base>/<scenario>-seeds-summary.csv`.
pub fn report(
    base: &std::path::Path,
    seeded: &[Option<(String, u64)>],
    results: &[anyhow::Result<RunSummary>],
) -> anyhow::Result<()> {
    let mut names: Vec<&str> = Vec::new();
    for (name, _) in seeded.iter().flatten() {
        if !names.contains(&name.as_str()) {
            names.push(name);
        }
    }
    if !names.is_empty() {
        std::fs::create_dir_all(base)?;
    }
    for name in names {
        let of: Vec<(u64, &anyhow::Result<RunSummary>)> = seeded
            .iter()
            .zip(results)
            .filter_map(|(s, r)| s.as_ref().filter(|(n, _)| n == name).map(|(_, k)| (*k, r)))
            .collect();
        let warnings: Vec<(u64, String)> = of
            .iter()
            .filter_map(|(k, r)| {
                let w = r.as_ref().ok()?.chatter.warning.clone()?;
                Some((*k, w))
            })
            .collect();
        for line in warning_lines(name, of.len(), &warnings) {
            eprintln!("{line}");
        }
        let ran: Vec<&RunSummary> = of.iter().filter_map(|(_, r)| r.as_ref().ok()).collect();
        let (csv, lines) = summary(name, &ran);
        let file = base.join(format!("{name}-seeds-summary.csv"));
        crate::output::write_atomic(&file, csv.as_bytes())?;
        for line in lines {
            println!("{line}");
        }
        println!("summary across seeds in {}", file.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_sharing_a_warning_make_one_line() {
        let w = |k: &str, r: &str| {
            format!(
                "the controller chatters in {k} of 20 cycles (p99 tension rate {r} N/ms, limit 5)"
            )
        };
        let lines = warning_lines(
            "sim1-noisy",
            5,
            &[
                (1, w("18", "7.1")),
                (2, w("20", "6.2")),
                (4, w("19", "9.0")),
                (5, "something else".into()),
            ],
        );
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert_eq!(
            lines[0],
            "warning: sim1-noisy, 3 of 5 seeds (1-2, 4): the controller chatters in 18 to 20 of 20 cycles (p99 tension rate 6.2 to 9.0 N/ms, limit 5)"
        );
        assert_eq!(ranges(&[7, 1, 2, 3, 9]), "1-3, 7, 9");
        let (mean, std, lo, hi, n) = stats(&[1.0, 2.0, 3.0]);
        assert_eq!((mean, std, lo, hi, n), (2.0, 1.0, 1.0, 3.0, 3));
    }
}
