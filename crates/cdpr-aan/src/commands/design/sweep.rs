//! `sweep`: a grid of scenario values, its table, charts and best point.

#[allow(clippy::wildcard_imports)]
use super::*;

/// Arguments of `sweep`.
#[derive(Args)]
pub struct SweepArgs {
    /// Base scenario: built-in name or TOML file.
    scenario: String,
    /// KEY=START:STOP:COUNT for any numeric scenario key (subject.ability=0:1:11), KEY[i]=...
    /// for one component of a vector key (controller.kp[0]=10:200:11); `log:START:STOP:COUNT`
    /// for log-spaced values. Repeat for a grid.
    #[arg(long = "param", value_name = "KEY=START:STOP:COUNT")]
    params: Vec<String>,
    /// KEY=START:STOP:COUNT of factors on a key: a vector is multiplied whole, keeping the
    /// ratios of its components (controller.kp=0.5:2:4). Repeat for a grid.
    #[arg(long = "scale", value_name = "KEY=START:STOP:COUNT")]
    scales: Vec<String>,
    /// Report the point with the smallest value of this last-cycle metric (a key of a cycle
    /// in summary.json, e.g. effort_integral), among those that meet every --subject-to.
    #[arg(long, value_name = "METRIC")]
    minimize: Option<String>,
    /// A constraint on a last-cycle metric for --minimize, e.g. "rms_position_error_m<=0.03"
    /// (<=, >=, < or >). Repeat for several.
    #[arg(long = "subject-to", value_name = "METRIC<=VALUE")]
    subject_to: Vec<String>,
    /// Run every point with both the AAN (10) and the PD-type (23) law.
    #[arg(long)]
    compare_law: bool,
    /// Gait cycles per run instead of the scenario's.
    #[arg(long, value_name = "N")]
    cycles: Option<u32>,
    /// Output folder (default results/sweep-<name>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// `cdpr-aan sweep`.
pub fn sweep(args: SweepArgs) -> Result<()> {
    let base = Scenario::resolve(&args.scenario)?;
    cdpr_sim::run::preflight(&base)?;
    let mut params: Vec<ParamRange> = args
        .params
        .iter()
        .map(|p| ParamRange::parse(p))
        .collect::<Result<_, _>>()?;
    for s in &args.scales {
        let (key, range) = s
            .split_once('=')
            .with_context(|| format!("--scale `{s}` must be KEY=START:STOP:COUNT"))?;
        params.push(ParamRange::parse(&format!("{key}*={range}"))?);
    }
    if params.is_empty() {
        bail!("give at least one --param or --scale, e.g. --param subject.ability=0:1:11");
    }
    let objective = match &args.minimize {
        Some(m) => Some(Objective::parse(m, &args.subject_to)?),
        None if !args.subject_to.is_empty() => {
            bail!(
                "--subject-to needs --minimize METRIC: what to choose among the points that meet it"
            )
        }
        None => None,
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::output::default_out(&format!("sweep-{}", base.name)));
    let reshapes = params
        .iter()
        .any(|p| p.key.starts_with("controller.neurons") || p.key.starts_with("controller.centre"));
    let w0 = if reshapes {
        None
    } else {
        Some(
            initial_weights(&base, base.controller.config().neurons(), 0)
                .context("initial weights of the base scenario")?,
        )
    };
    let options = RunOptions {
        cycles: args.cycles,
        initial_weights: w0,
    };
    let runs = size(&params, args.compare_law);
    if runs > crate::commands::MAX_RUNS {
        bail!(
            "the sweep has {} points, more than the {} allowed: use fewer values per --param",
            if runs == usize::MAX {
                "too many".to_string()
            } else {
                runs.to_string()
            },
            crate::commands::MAX_RUNS
        );
    }
    // validate the whole grid before running anything: every point's keys and values, and
    // every check its run would make before its first step
    let grid = cdpr_sim::sweep::grid(&base, &params, args.compare_law)?;
    for (k, (values, s)) in grid.iter().enumerate() {
        if let Err(e) = cdpr_sim::run::preflight(s) {
            let mut at: Vec<String> = values
                .iter()
                .map(|(key, v)| {
                    let v = format!("{v:?}");
                    format!("{key}={}", v.strip_suffix(".0").unwrap_or(&v))
                })
                .collect();
            if args.compare_law {
                at.push(format!("law {:?}", s.controller.law).to_lowercase());
            }
            bail!(
                "sweep point {} of {} ({}) cannot run: {e}; nothing was run",
                k + 1,
                grid.len(),
                at.join(", ")
            );
        }
    }
    let target = out;
    let started = Started::now();
    let folder = OutputFolder::begin(&target)?;
    let out = folder.path().to_path_buf();
    let bar = progress(size(&params, args.compare_law) as u64, "sweep");
    let points = run_sweep(&base, &params, args.compare_law, &options, &|| bar.inc(1))?;
    bar.finish_and_clear();
    write_atomic(
        &out.join("sweep.csv"),
        sweep_csv(&params, &points).as_bytes(),
    )?;
    let best = objective.as_ref().map(|o| o.choose(&points));
    if params.len() == 2 {
        grid_charts(
            &out,
            &params,
            &points,
            best.as_ref().and_then(|b| b.index),
            objective.as_ref(),
        )?;
    }
    if let (Some(o), Some(b)) = (&objective, &best) {
        write_atomic(
            &out.join("best.json"),
            serde_json::to_string_pretty(&o.report(b, &points))?.as_bytes(),
        )?;
    }
    if params.len() == 1 {
        let key = &params[0].axis_title();
        let laws: Vec<&str> = if args.compare_law {
            vec!["aan", "pd"]
        } else {
            vec![points[0].law.name()]
        };
        for (col, label, get) in METRICS {
            let mut chart = Chart::new(&format!("{label} against {key} (last cycle)"), key, label)
                .markers()
                .y_from_zero();
            if params[0].log {
                chart = chart.log_x();
            }
            for law in &laws {
                // a failed point is a gap in its line, with a cross and its reason
                let pts = points
                    .iter()
                    .filter(|p| p.law.name() == *law)
                    .map(|p| (p.values[0].1, p.result.as_ref().map_or(f64::NAN, get)))
                    .collect();
                chart = chart.line(
                    if *law == "aan" {
                        "AAN (10)"
                    } else {
                        "PD-type (23)"
                    },
                    pts,
                );
            }
            for p in points.iter().filter(|p| laws.contains(&p.law.name())) {
                if let Err(why) = &p.result {
                    chart = chart.failed(p.values[0].1, &format!("{}: {why}", p.law));
                }
            }
            chart.save(&out, col)?;
        }
    }
    manifest::write_study_of(
        &out,
        &started,
        &base,
        args.cycles.unwrap_or(base.cycles),
        options.initial_weights.as_deref(),
        &[
            ("params", serde_json::json!(args.params)),
            ("scales", serde_json::json!(args.scales)),
            ("minimize", serde_json::json!(args.minimize)),
            ("subject_to", serde_json::json!(args.subject_to)),
            ("compare_law", serde_json::json!(args.compare_law)),
        ],
    )?;
    folder.publish_unless_interrupted()?;
    let failed = points.iter().filter(|p| p.result.is_err()).count();
    let ranked_by = args.minimize.as_deref().unwrap_or("rms_position_error_m");
    print!("{}", sweep_table(&points, ranked_by));
    if let (Some(o), Some(b)) = (&objective, &best) {
        println!("{}", o.sentence(b, &points));
    }
    println!(
        "{} runs ({failed} failed) in {:.2} s; every metric of every point in {}, plots beside it",
        points.len(),
        started.elapsed_s(),
        target.join("sweep.csv").display()
    );
    Ok(())
}

/// Failed points listed one by one in the terminal table; the rest are counted.
pub(super) const TABLE_FAILED_ROWS: usize = 8;

/// The terminal's view of a sweep: the point with the smallest and the largest `metric`
/// (a last-cycle metric), and the failed points with their reasons; every point and metric
/// is in sweep.csv.
pub(super) fn sweep_table(points: &[SweepPoint], metric_name: &str) -> String {
    let at = |p: &SweepPoint| {
        p.values
            .iter()
            .map(|(k, v)| format!("{k}={}", cdpr_core::math::Short(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let value = |p: &SweepPoint| {
        p.result
            .as_ref()
            .ok()
            .and_then(|m| metric(m, metric_name))
            .filter(|v| v.is_finite())
    };
    let mut ranked: Vec<(f64, &SweepPoint)> = points
        .iter()
        .filter_map(|p| value(p).map(|v| (v, p)))
        .collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut s = String::new();
    // the ranked metric is a column of its own unless it is one of the three always shown
    let extra = (!TABLE_METRICS.contains(&metric_name)).then_some(metric_name);
    let width = extra.map_or(0, |m| m.len().max(13));
    let row = |s: &mut String, what: &str, p: &SweepPoint| {
        let m = p.result.as_ref().ok();
        let num = |f: fn(&cdpr_sim::metrics::CycleMetrics) -> f64| {
            m.map_or("-".to_string(), |m| crate::tables::sig4(f(m)))
        };
        let ranked = extra.map_or(String::new(), |name| {
            let v = m.and_then(|m| metric(m, name));
            let v = v.map_or("-".to_string(), crate::tables::sig4);
            format!(" {v:>width$}")
        });
        let _ = writeln!(
            s,
            "{what:<16} {:<4}{ranked} {:>13} {:>13} {:>13}  {}",
            p.law.name(),
            num(|m| m.rms_position_error_m),
            num(|m| m.effort_integral),
            num(|m| m.max_tension_n),
            at(p)
        );
    };
    let _ = writeln!(
        s,
        "{:<16} {:<4}{} {:>13} {:>13} {:>13}  point",
        "",
        "law",
        extra.map_or(String::new(), |name| format!(" {name:>width$}")),
        "RMS error m",
        "effort N s",
        "max tension N"
    );
    // with a column of its own, the ranked metric is named there
    let (least, most) = match extra {
        Some(_) => ("smallest".to_string(), "largest".to_string()),
        None => (
            format!("smallest {}", short_metric(metric_name)),
            format!("largest {}", short_metric(metric_name)),
        ),
    };
    if let (Some(first), Some(last)) = (ranked.first(), ranked.last()) {
        row(&mut s, &least, first.1);
        if ranked.len() > 1 {
            row(&mut s, &most, last.1);
        }
    }
    let failed: Vec<&SweepPoint> = points.iter().filter(|p| p.result.is_err()).collect();
    for p in failed.iter().take(TABLE_FAILED_ROWS) {
        let why = p.result.as_ref().err().cloned().unwrap_or_default();
        let _ = writeln!(s, "{:<16} {:<4} {}: {why}", "failed", p.law.name(), at(p));
    }
    if failed.len() > TABLE_FAILED_ROWS {
        let _ = writeln!(
            s,
            "{:<16} and {} more (sweep.csv has every reason)",
            "failed",
            failed.len() - TABLE_FAILED_ROWS
        );
    }
    s
}

/// The metrics every row of the terminal table shows (summary.json names).
const TABLE_METRICS: [&str; 3] = ["rms_position_error_m", "effort_integral", "max_tension_n"];

/// A metric's name short enough for the table's first column.
pub(super) fn short_metric(name: &str) -> &str {
    match name {
        "rms_position_error_m" => "error",
        "effort_integral" => "effort",
        other if other.len() <= 7 => other,
        _ => "metric",
    }
}

/// A last-cycle metric of a point by its summary.json name.
pub(super) fn metric(m: &cdpr_sim::metrics::CycleMetrics, name: &str) -> Option<f64> {
    serde_json::to_value(m).ok()?.get(name)?.as_f64()
}

/// `--minimize METRIC --subject-to ...`.
pub(super) struct Objective {
    metric: String,
    constraints: Vec<(String, &'static str, f64)>,
}

/// The chosen point: its index in the sweep, or none that meets the constraints.
pub(super) struct Best {
    index: Option<usize>,
    feasible: usize,
}

impl Objective {
    fn parse(metric: &str, constraints: &[String]) -> Result<Self> {
        let known = serde_json::to_value(cdpr_sim::metrics::CycleMetrics::default())?;
        let check = |name: &str, what: &str| -> Result<()> {
            if known
                .get(name)
                .and_then(serde_json::Value::as_f64)
                .is_none()
            {
                let names: Vec<&str> = known
                    .as_object()
                    .map(|o| {
                        o.iter()
                            .filter(|(_, v)| v.is_number())
                            .map(|(k, _)| k.as_str())
                            .collect()
                    })
                    .unwrap_or_default();
                bail!(
                    "{what} `{name}` is not a metric of a cycle: one of {}",
                    names.join(", ")
                );
            }
            Ok(())
        };
        check(metric, "--minimize")?;
        let mut parsed = Vec::new();
        for c in constraints {
            let op = ["<=", ">=", "<", ">"]
                .into_iter()
                .find(|op| c.contains(op))
                .with_context(|| {
                    format!("--subject-to `{c}` must be METRIC<=VALUE (or >=, <, >)")
                })?;
            let (name, value) = c.split_once(op).unwrap_or_default();
            let (name, value) = (name.trim(), value.trim());
            check(name, "--subject-to")?;
            let v: f64 = value
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .with_context(|| format!("--subject-to `{c}`: `{value}` is not a finite number"))?;
            parsed.push((name.to_string(), op, v));
        }
        Ok(Self {
            metric: metric.to_string(),
            constraints: parsed,
        })
    }

    fn meets(&self, m: &cdpr_sim::metrics::CycleMetrics) -> bool {
        self.constraints.iter().all(|(name, op, v)| {
            metric(m, name).is_some_and(|x| match *op {
                "<=" => x <= *v,
                ">=" => x >= *v,
                "<" => x < *v,
                _ => x > *v,
            })
        })
    }

    fn choose(&self, points: &[SweepPoint]) -> Best {
        let mut best: Option<(usize, f64)> = None;
        let mut feasible = 0;
        for (k, p) in points.iter().enumerate() {
            let Ok(m) = &p.result else { continue };
            if !self.meets(m) {
                continue;
            }
            feasible += 1;
            if let Some(v) = metric(m, &self.metric).filter(|v| v.is_finite())
                && best.is_none_or(|(_, b)| v < b)
            {
                best = Some((k, v));
            }
        }
        Best {
            index: best.map(|(k, _)| k),
            feasible,
        }
    }

    fn constraint_text(&self) -> String {
        if self.constraints.is_empty() {
            return "no constraint".into();
        }
        self.constraints
            .iter()
            .map(|(n, op, v)| format!("{n} {op} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn sentence(&self, best: &Best, points: &[SweepPoint]) -> String {
        match best.index {
            None => format!(
                "no point meets {} (0 of {} runs): nothing to choose; widen the ranges or relax the constraints",
                self.constraint_text(),
                points.len()
            ),
            Some(k) => {
                let p = &points[k];
                let at: Vec<String> = p
                    .values
                    .iter()
                    .map(|(n, v)| format!("{n} = {}", cdpr_core::math::Short(*v)))
                    .collect();
                let value = p
                    .result
                    .as_ref()
                    .ok()
                    .and_then(|m| metric(m, &self.metric))
                    .unwrap_or(f64::NAN);
                format!(
                    "best point: {} (law {}): {} = {}, the smallest of the {} of {} runs that meet {}",
                    at.join(", "),
                    p.law,
                    self.metric,
                    cdpr_core::math::Short(value),
                    best.feasible,
                    points.len(),
                    self.constraint_text()
                )
            }
        }
    }

    fn report(&self, best: &Best, points: &[SweepPoint]) -> serde_json::Value {
        serde_json::json!({
            "minimize": self.metric,
            "subject_to": self.constraints.iter().map(|(n, op, v)| format!("{n}{op}{v}")).collect::<Vec<_>>(),
            "feasible_points": best.feasible,
            "points": points.len(),
            "best": best.index.map(|k| {
                let p = &points[k];
                serde_json::json!({
                    "values": p.values.iter().map(|(n, v)| (n.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
                    "law": p.law,
                    "metrics": p.result.as_ref().ok(),
                })
            }),
            "sentence": self.sentence(best, points),
        })
    }
}

/// Heat maps of every metric over a 2-D sweep (one per law), the chosen point outlined and
/// the points that break a `--subject-to` greyed, with a legend that says so.
pub(super) fn grid_charts(
    out: &std::path::Path,
    params: &[ParamRange],
    points: &[SweepPoint],
    best: Option<usize>,
    objective: Option<&Objective>,
) -> Result<()> {
    let constrained = objective.filter(|o| !o.constraints.is_empty());
    let (xs, ys) = (params[0].values(), params[1].values());
    let mut laws: Vec<&str> = points.iter().map(|p| p.law.name()).collect();
    laws.dedup();
    laws.sort_unstable();
    laws.dedup();
    for law in &laws {
        // points are in grid order: the first parameter outer, the second inner
        let of_law: Vec<(usize, &SweepPoint)> = points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.law.name() == *law)
            .collect();
        for (col, label, get) in METRICS {
            let mut values = vec![None; xs.len() * ys.len()];
            let mut greyed = vec![false; xs.len() * ys.len()];
            let mut marked = None;
            for (n, (k, p)) in of_law.iter().enumerate() {
                let (i, j) = (n / ys.len(), n % ys.len());
                values[j * xs.len() + i] = p.result.as_ref().ok().map(get);
                greyed[j * xs.len() + i] = match (constrained, &p.result) {
                    (Some(o), Ok(m)) => !o.meets(m),
                    _ => false,
                };
                if best == Some(*k) {
                    marked = Some((i, j));
                }
            }
            let suffix = if laws.len() > 1 {
                format!("_{law}")
            } else {
                String::new()
            };
            GridChart {
                title: format!(
                    "{label}, last cycle ({law} law){}",
                    if marked.is_some() {
                        "; red: the chosen point"
                    } else {
                        ""
                    }
                ),
                x: (params[0].axis_title(), xs.clone()),
                y: (params[1].axis_title(), ys.clone()),
                values,
                value_label: label.to_string(),
                marked,
                legend: constrained.map(|o| {
                    format!(
                        "grey: breaks --subject-to {} ({} of {} points of this law)",
                        o.constraint_text(),
                        greyed.iter().filter(|g| **g).count(),
                        of_law.len()
                    )
                }),
                greyed,
            }
            .save(out, &format!("{col}{suffix}"))?;
        }
    }
    Ok(())
}
