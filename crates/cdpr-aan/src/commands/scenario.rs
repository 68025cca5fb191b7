//! `scenario list` and `scenario show`: the built-in scenarios, and any scenario as TOML
//! with every key.

use anyhow::Result;
use cdpr_sim::Scenario;
use clap::Subcommand;

/// `scenario` subcommands.
#[derive(Subcommand)]
pub enum ScenarioAction {
    /// List the built-in scenarios.
    List,
    /// Print a scenario (built-in name or file) as TOML with every key, to copy and edit.
    Show {
        /// Built-in name (sim1, sim2, sim3) or TOML path.
        name: String,
    },
}

/// `cdpr-aan scenario ...`.
pub fn scenario(action: ScenarioAction) -> Result<()> {
    match action {
        ScenarioAction::List => {
            for name in Scenario::builtin_names() {
                let s = Scenario::resolve(name)?;
                println!("{name:6} {}", s.description);
            }
        }
        ScenarioAction::Show { name } => match Scenario::builtin_text(&name) {
            Some(text) => {
                let s = Scenario::resolve(&name)?;
                print!(
                    "{text}\n# --- every key, with the values this scenario uses ---\n{}",
                    comment_out(&every_key(&s, ""))
                );
            }
            // a file: its keys as they are, the unset ones as comments
            None => print!("{}", every_key(&Scenario::resolve(&name)?, "# ")),
        },
    }
    Ok(())
}

/// A scenario's TOML with every key the file accepts: the ones it writes, and the ones it
/// leaves out when unset ([`OPTIONAL_KEYS`] with an example, every other one the types'
/// deserializers name ([`accepted_keys`]) with its default or `...`), those added in their
/// sections as lines starting with `prefix`.
fn every_key(s: &Scenario, prefix: &str) -> String {
    let base = s.to_toml();
    let written: toml::Table = toml::from_str(&base).unwrap_or_default();
    let mut extra: Vec<(String, String, String)> = OPTIONAL_KEYS
        .iter()
        .map(|(a, b, c)| (a.to_string(), b.to_string(), c.to_string()))
        .collect();
    let known = |extra: &[(String, String, String)], section: &str, key: &str| {
        extra.iter().any(|e| e.0 == section && e.1 == key)
    };
    for key in accepted_keys(&[]).unwrap_or_default() {
        match accepted_keys(&[key.as_str()]) {
            Some(keys) => {
                let table = written.get(&key).and_then(toml::Value::as_table);
                for k in keys {
                    if !table.is_some_and(|t| t.contains_key(&k)) && !known(&extra, &key, &k) {
                        let line = format!(
                            "{k} = {}   # unset by default (docs/scenario.md)",
                            default_value(&key, &k)
                        );
                        extra.push((key.clone(), k, line));
                    }
                }
            }
            None if !written.contains_key(&key) && !known(&extra, "", &key) => {
                let line = format!("{key} = ...   # unset by default (docs/scenario.md)");
                extra.push((String::new(), key, line));
            }
            None => {}
        }
    }
    with_optional_keys(&base, prefix, &extra)
}

/// The value a key of a section left out takes by default, as TOML, where the section's
/// type says it (the drives and sensors, off), otherwise `...`.
fn default_value(section: &str, key: &str) -> String {
    let defaults = match section {
        "actuators" => toml::Value::try_from(cdpr_sim::actuators::ActuatorSection::default()),
        "sensors" => toml::Value::try_from(cdpr_sim::sensors::SensorSection::default()),
        _ => return "...".into(),
    };
    defaults
        .ok()
        .and_then(|t| t.get(key).map(ToString::to_string))
        .unwrap_or_else(|| "...".into())
}

/// The keys a scenario file accepts at `path` (the top level, or a section), as the types'
/// deserializers name them: the error of a file with one unknown key there lists them.
/// `None` where `path` is not a section.
pub fn accepted_keys(path: &[&str]) -> Option<Vec<String>> {
    const PROBE: &str = "__not_a_key__";
    let text = if path.is_empty() {
        format!("{PROBE} = 1\n")
    } else {
        format!("[{}]\n{PROBE} = 1\n", path.join("."))
    };
    let message = match toml::from_str::<Scenario>(&text) {
        Ok(_) => return None,
        Err(e) => e.message().to_string(),
    };
    let rest = message.split_once(&format!("unknown field `{PROBE}`"))?.1;
    let expected = rest.split_once("expected")?.1;
    Some(
        expected
            .split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect(),
    )
}

/// Keys a scenario leaves out when unset, with what they take: (section, key, line).
const OPTIONAL_KEYS: [(&str, &str, &str); 12] = [
    (
        "",
        "robot",
        "robot = \"my-robot.toml\"   # a robot file (`cdpr-aan robot > my-robot.toml`), relative to this file; unset: the paper's robot",
    ),
    (
        "trajectory",
        "path",
        "path = \"walk.csv\"   # kind = \"csv\": one cycle t,x,y,phi (s, m, m, rad), relative to this file",
    ),
    (
        "subject",
        "path",
        "path = \"wrench.csv\"   # kind = \"recorded\": one cycle t,fx,fy,mz (s, N, N, N m)",
    ),
    (
        "trajectory",
        "period",
        "period = 3.0   # s, one cycle; unset: 3 s for the gait, the file's own for kind = \"csv\" (set: stretched to it)",
    ),
    (
        "trajectory",
        "center",
        "center = [-0.05, 0.55]   # kind = \"excitation\": the centre of the figure (m)",
    ),
    (
        "trajectory",
        "amplitude",
        "amplitude = [0.3, 0.3, 0.1]   # kind = \"excitation\": amplitudes in x, y (m) and phi (rad)",
    ),
    (
        "controller",
        "centres",
        "centres = [-7.0, -3.5, 0.0, 3.5, 7.0]   # one per neuron, overrides neurons and centre_range; unset: evenly spaced",
    ),
    (
        "controller",
        "weight_support",
        "weight_support = 1.0   # share of the weight the laws other than aan and pd hold; unset: the law's",
    ),
    (
        "link",
        "watchdog_periods",
        "watchdog_periods = 5   # no longer read: refused, set supervisor.watchdog_periods instead",
    ),
    (
        "simulation",
        "tension_method",
        "tension_method = \"paper\"   # or \"bounded\"; unset: paper for 4 cables, bounded for 5 to 8",
    ),
    (
        "faults",
        "true_robot",
        "true_robot = \"robot-as-built.toml\"   # the robot as built, which the emulated robot is (same cable count), relative to this file; unset: as drawn",
    ),
    (
        "limits",
        "assistance_cap",
        "assistance_cap = 30.0   # N, cap on the assistance beyond weight support; unset: none",
    ),
];

/// A scenario's TOML with the keys it leaves out when unset, `(section, key, line)`, added
/// as lines starting with `prefix` (after the section's last key, or in a section of their
/// own), so `scenario show` lists every key.
fn with_optional_keys(toml_text: &str, prefix: &str, keys: &[(String, String, String)]) -> String {
    let mut sections: Vec<(String, Vec<String>)> = vec![(String::new(), Vec::new())];
    for line in toml_text.lines() {
        let t = line.trim();
        if t.starts_with('[') && t.ends_with(']') {
            sections.push((
                t.trim_matches(|c| c == '[' || c == ']').to_string(),
                Vec::new(),
            ));
        }
        if let Some(last) = sections.last_mut() {
            last.1.push(line.to_string());
        }
    }
    for (section, key, line) in keys {
        let has = |lines: &[String]| {
            lines
                .iter()
                .any(|l| l.split_once('=').is_some_and(|(k, _)| k.trim() == key))
        };
        match sections.iter_mut().find(|(name, _)| name == section) {
            Some((_, lines)) if has(lines) => {}
            Some((_, lines)) => {
                // after the section's last key line
                let at = lines
                    .iter()
                    .rposition(|l| !l.trim().is_empty())
                    .map_or(lines.len(), |i| i + 1);
                lines.insert(at, format!("{prefix}{line}"));
            }
            None => sections.push((
                section.to_string(),
                vec![
                    String::new(),
                    format!("{prefix}[{section}]"),
                    format!("{prefix}{line}"),
                ],
            )),
        }
    }
    let mut out = String::new();
    for (_, lines) in sections {
        for l in lines {
            out.push_str(&l);
            out.push('\n');
        }
    }
    out
}

fn comment_out(text: &str) -> String {
    text.lines()
        .map(|l| {
            if l.is_empty() {
                "\n".to_string()
            } else {
                format!("# {l}\n")
            }
        })
        .collect()
}
