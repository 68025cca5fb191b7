//! The browser view: `cdpr-aan view DIR` serves a page (embedded in the binary, with the
//! vendored uPlot) that animates a run and plots its time series; `--html` writes the page
//! and its data as one file; `simulate --view PORT` streams a run live by server-sent events.
//!
//! The page asks for `/runs.json` (the runs of the folder: one, or the sims of `reproduce`),
//! `/run/<name>.json` (one run, decimated) and, live, `/events`.

use anyhow::{Context, Result, bail};
use cdpr_io::session_log::{SessionPeriod, read_session_log};
use cdpr_sim::robot_file::{RobotFile, RobotFileExt};
use cdpr_sim::run::{Observer, RunInfo, SampleView};
use cdpr_sim::{SimError, timeseries};
use clap::Args;
use serde_json::{Value, json};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

mod catalogue;
pub mod clinic;
mod files;
mod hub;
mod live;
mod server;

use catalogue::catalogue;

pub use live::Live;

const PAGE: &str = include_str!("../../web/index.html");
const SCRIPT: &str = include_str!("../../web/view.js");
const STYLE: &str = include_str!("../../web/view.css");
const UPLOT_JS: &str = include_str!("../../web/vendor/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../../web/vendor/uPlot.min.css");

/// Most samples of a run sent to the page: longer runs are decimated to this.
pub const MAX_PAGE_SAMPLES: usize = 20_000;

/// The columns the page uses (the rest of the time series stays in the file).
const PAGE_COLUMNS: [&str; 20] = [
    "cycle",
    "t",
    "x",
    "y",
    "phi",
    "x_d",
    "y_d",
    "phi_d",
    "e_x",
    "e_y",
    "e_phi",
    "tau0_x",
    "tau0_y",
    "tau0_phi",
    "fhat_x",
    "fhat_y",
    "fhat_phi",
    "w_hat_norm",
    "saturated",
    "closure_margin",
];

/// Arguments of `view`.
#[derive(Args)]
pub struct ViewArgs {
    /// A results folder of `simulate`, `serve` (its session.mcap) or `reproduce` (a run
    /// picker), or of `sweep` or `robustness` (their table).
    dir: PathBuf,
    /// Port on 127.0.0.1 (0: any free port, printed).
    #[arg(long, default_value_t = 8123)]
    port: u16,
    /// Address to listen on; only loopback by default (the page has no authentication).
    #[arg(long, default_value = "127.0.0.1")]
    bind: String,
    /// Open the page in the default browser.
    #[arg(long)]
    open: bool,
    /// Write one self-contained HTML file (page, plots and data, no network) instead of serving.
    #[arg(long, value_name = "OUT.html")]
    html: Option<PathBuf>,
}

/// The page with its assets inlined (served and written alike); `data` is embedded when
/// given, gzip-compressed and in base64 (the page inflates it with the browser's
/// `DecompressionStream`; base64 has no `<`, so nothing in the data can end the script).
fn page(data: Option<&Value>) -> String {
    let embedded = match data {
        Some(v) => format!(
            "<script>window.CDPR_DATA_GZ = \"{}\";</script>",
            base64(&gzip(v.to_string().as_bytes()))
        ),
        None => String::new(),
    };
    // the data last: nothing in it is taken for a marker
    PAGE.replace("/*STYLE*/", &format!("{UPLOT_CSS}\n{STYLE}"))
        .replace("/*UPLOT*/", UPLOT_JS)
        .replace("/*SCRIPT*/", SCRIPT)
        .replace("<!--DATA-->", &embedded)
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    // writing to memory cannot fail
    let _ = e.write_all(bytes);
    e.finish().unwrap_or_default()
}

/// Standard base64 (RFC 4648, with padding).
fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Most bytes of a decompressed `timeseries.csv.gz` the view reads.
const MAX_DECOMPRESSED_BYTES: u64 = 4 << 30;

/// Longest line of a time series the view reads (a row is a few hundred bytes).
const MAX_LINE_BYTES: usize = 64 << 10;

/// Opens `timeseries.csv` or `timeseries.csv.gz` of `dir` as lines.
fn open_series(dir: &Path) -> Result<Option<files::Lines<Box<dyn Read>>>> {
    for (name, gz) in [("timeseries.csv", false), ("timeseries.csv.gz", true)] {
        if let Some((f, _)) = files::open(dir, name, files::MAX_FILE_BYTES)? {
            let what = dir.join(name).display().to_string();
            let inner: Box<dyn Read> = if gz {
                Box::new(flate2::read::GzDecoder::new(f).take(MAX_DECOMPRESSED_BYTES))
            } else {
                Box::new(f)
            };
            return Ok(Some(files::Lines::new(inner, MAX_LINE_BYTES, what)));
        }
    }
    Ok(None)
}

/// The time series of `dir`, decimated to at most `max_samples` rows: a map of the
/// page's columns to arrays, with `supervisor` as state names.
fn read_series(dir: &Path, max_samples: usize) -> Result<Option<Value>> {
    let rows = match open_series(dir)? {
        None => return Ok(None),
        Some(mut r) => {
            let mut n = 0usize;
            while r.next_line()?.is_some() {
                n += 1;
            }
            n.saturating_sub(1)
        }
    };
    let every = rows.div_ceil(max_samples.max(1)).max(1);
    let Some(mut reader) = open_series(dir)? else {
        return Ok(None);
    };
    let header = reader.next_line()?.unwrap_or_default();
    let names: Vec<String> = header.trim().split(',').map(str::to_string).collect();
    let wanted: Vec<(usize, String)> = names
        .iter()
        .enumerate()
        .filter(|(_, n)| PAGE_COLUMNS.contains(&n.as_str()) || n.starts_with("tension_cmd_"))
        .map(|(i, n)| (i, n.clone()))
        .collect();
    let state = names.iter().position(|n| n == "supervisor");
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); wanted.len()];
    let mut states: Vec<String> = Vec::new();
    let mut k = 0usize;
    while let Some(line) = reader.next_line()? {
        k += 1;
        if (k - 1) % every != 0 {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != names.len() {
            continue; // a torn last line of an old (v0.1) file
        }
        for ((i, _), col) in wanted.iter().zip(columns.iter_mut()) {
            col.push(fields[*i].parse().unwrap_or(f64::NAN));
        }
        if let Some(s) = state {
            states.push(fields[s].to_string());
        }
    }
    let mut map = serde_json::Map::new();
    for ((_, name), col) in wanted.into_iter().zip(columns) {
        map.insert(name, compact_column(col));
    }
    map.insert("supervisor".into(), json!(states));
    Ok(Some(json!({"every": every, "rows": rows, "columns": map})))
}

/// A column as JSON numbers, rounded to 7 significant digits (far below a pixel of any
/// plot or of the animation); JSON has no NaN: nulls (the page draws gaps).
fn compact_column(col: Vec<f64>) -> Value {
    Value::Array(
        col.into_iter()
            .map(|v| {
                if v.is_finite() {
                    let r: f64 = format!("{v:.6e}").parse().unwrap_or(v);
                    json!(r)
                } else {
                    Value::Null
                }
            })
            .collect(),
    )
}

/// One period of a `serve` session as a row of the page's columns (the names of
/// `timeseries.csv`), from the typed messages of its five topics; `period` is the gait
/// cycle's (s). A non-finite value is a null (a gap in the plots).
pub fn session_row(p: &SessionPeriod, period: f64) -> serde_json::Map<String, Value> {
    let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    let (m, d, c, ten, sup) = (
        &p.measurement,
        &p.desired,
        &p.control,
        &p.tensions,
        &p.supervisor,
    );
    let mut row = serde_json::Map::new();
    // the session's clock, as summary.json counts its cycles
    row.insert(
        "cycle".into(),
        json!(f64::from(cdpr_sim::metrics::cycle_of(m.t, period))),
    );
    row.insert("t".into(), num(m.t));
    for (k, axis) in ["x", "y", "phi"].iter().enumerate() {
        row.insert(axis.to_string(), m.pose.map_or(Value::Null, |q| num(q[k])));
        row.insert(format!("{axis}_d"), num(d.pose[k]));
        row.insert(format!("e_{axis}"), num(c.error[k]));
        row.insert(format!("tau0_{axis}"), num(c.tau0[k]));
        row.insert(format!("fhat_{axis}"), num(c.f_hat[k]));
    }
    row.insert("w_hat_norm".into(), num(c.weight_norm));
    for (i, &v) in ten.tensions.iter().enumerate() {
        row.insert(format!("tension_cmd_{}", i + 1), num(v));
    }
    row.insert("saturated".into(), json!(u8::from(ten.saturated)));
    row.insert(
        "closure_margin".into(),
        sup.closure_margin.map_or(Value::Null, num),
    );
    row.insert("supervisor".into(), json!(sup.state));
    // the link and timing of the period, for the live page's counters
    row.insert("sequence".into(), json!(m.sequence));
    row.insert("compute_us".into(), num(sup.compute_us));
    row.insert(
        "round_trip_us".into(),
        sup.round_trip_us.map_or(Value::Null, num),
    );
    row
}

/// Most bytes of a `session.mcap` the view reads.
const MAX_SESSION_BYTES: u64 = 1 << 30;

/// The time series of a `serve` folder, from `session.mcap`, decimated like [`read_series`].
/// A session whose writer died (no footer, a torn last chunk) is read up to its last
/// complete record and marked `"partial": true`.
fn read_session(dir: &Path, max_samples: usize) -> Result<Option<Value>> {
    let path = dir.join("session.mcap");
    let Some(bytes) = files::read(dir, "session.mcap", MAX_SESSION_BYTES)? else {
        return Ok(None);
    };
    let period = files::read(dir, "scenario.toml", files::MAX_FILE_BYTES)
        .ok()
        .flatten()
        .and_then(|_| {
            cdpr_sim::Scenario::resolve(&dir.join("scenario.toml").display().to_string()).ok()
        })
        .and_then(|s| s.trajectory().ok())
        .map_or(3.0, |t| t.period());
    let read = read_session_log(&bytes, &path.display().to_string())?;
    let every = read.periods.len().div_ceil(max_samples.max(1)).max(1);
    let mut columns = serde_json::Map::new();
    for (k, p) in read
        .periods
        .iter()
        .enumerate()
        .filter(|(k, _)| k % every == 0)
    {
        for (name, v) in session_row(p, period) {
            let col = columns
                .entry(name)
                .or_insert_with(|| Value::Array(vec![Value::Null; k / every]));
            if let Value::Array(a) = col {
                a.push(v);
            }
        }
    }
    Ok(Some(json!({
        "every": every,
        "rows": read.periods.len(),
        "columns": columns,
        "partial": read.partial,
        "unreadable": read.unreadable,
    })))
}

/// The geometry the page draws: anchors, attachments, tension limits.
fn robot_json(file: &RobotFile) -> Value {
    json!({
        "name": file.name,
        "anchors": file.cables.iter().map(|c| [c.anchor.x, c.anchor.y]).collect::<Vec<_>>(),
        "attachments": file.cables.iter().map(|c| [c.attachment.x, c.attachment.y]).collect::<Vec<_>>(),
        "tension_min": file.tension_min,
        "tension_max": file.tension_max,
    })
}

fn robot_of(dir: &Path) -> Result<RobotFile> {
    match files::read(dir, "robot.toml", files::MAX_FILE_BYTES)? {
        Some(bytes) => {
            let text = String::from_utf8(bytes)
                .map_err(|_| anyhow::anyhow!("{}: robot.toml is not UTF-8 text", dir.display()))?;
            RobotFile::from_toml(&text, &dir.join("robot.toml").display().to_string())
                .map_err(Into::into)
        }
        None => Ok(RobotFile::default()),
    }
}

/// One run folder as the page's JSON, its time series decimated to `max_samples`.
fn run_json(dir: &Path, name: &str, max_samples: usize) -> Result<Value> {
    let summary: Value = match files::read(dir, "summary.json", files::MAX_FILE_BYTES)? {
        Some(bytes) => serde_json::from_slice(&bytes)
            .with_context(|| format!("{}: summary.json is not JSON", dir.display()))?,
        None => Value::Null,
    };
    let series = match read_series(dir, max_samples)? {
        Some(s) => Some(s),
        None => read_session(dir, max_samples)?,
    };
    let partial = series
        .as_ref()
        .is_some_and(|s| s["partial"] == Value::Bool(true));
    Ok(json!({
        "name": name,
        "summary": summary,
        "robot": robot_json(&robot_of(dir)?),
        "series": series,
        "partial": partial,
        "dead_zone_m": cdpr_sim::metrics::DEAD_ZONE_M,
    }))
}

/// The start of every page this program writes, which marks an `--html` file it may replace.
fn page_mark() -> &'static [u8] {
    let end = PAGE
        .find("</title>")
        .map_or(PAGE.len(), |i| i + "</title>".len());
    &PAGE.as_bytes()[..end]
}

/// Most samples of a run embedded by `--html`: the plots are a few thousand pixels wide,
/// so this is below what a screen shows, and keeps a `reproduce` page small.
pub const MAX_HTML_SAMPLES: usize = 12_000;

/// `cdpr-aan view DIR`.
pub fn view(args: ViewArgs) -> Result<()> {
    if let Some(out) = &args.html {
        crate::output::check_target_file(out, page_mark())?;
    }
    let (runs, table) = catalogue(&args.dir)?;
    let index = json!({
        "runs": runs.iter().map(|(n, _)| n).collect::<Vec<_>>(),
        "table": table,
        "folder": args.dir.display().to_string(),
    });
    if let Some(out) = &args.html {
        let mut data = serde_json::Map::new();
        for (name, dir) in &runs {
            let run = run_json(dir, name, MAX_HTML_SAMPLES)?;
            note_partial(&run, dir);
            data.insert(name.clone(), run);
        }
        let all = json!({"index": index, "runs": data});
        crate::output::write_atomic(out, page(Some(&all)).as_bytes())?;
        println!(
            "{} written (open it in any browser; it needs no network)",
            out.display()
        );
        return Ok(());
    }
    let cache: Mutex<std::collections::HashMap<String, bytes::Bytes>> = Mutex::default();
    let runs = Arc::new(runs);
    let index = bytes::Bytes::from(index.to_string());
    let routes: server::Routes = Arc::new(move |path: &str| {
        if path == "/runs.json" {
            return Some(Ok(index.clone()));
        }
        let name = path.strip_prefix("/run/")?.strip_suffix(".json")?;
        let (name, dir) = runs.iter().find(|(n, _)| n == name)?;
        if let Some(hit) = cache.lock().ok().and_then(|c| c.get(name).cloned()) {
            return Some(Ok(hit));
        }
        Some(run_json(dir, name, MAX_PAGE_SAMPLES).map(|v| {
            note_partial(&v, dir);
            let body = bytes::Bytes::from(v.to_string());
            if let Ok(mut c) = cache.lock() {
                c.insert(name.clone(), body.clone());
            }
            body
        }))
    });
    let server = server::Server::bind(&args.bind, args.port, Arc::new(page(None)), routes, None)?;
    let url = format!("http://{}/", server.addr());
    println!("view of {} at {url} (Ctrl-C to stop)", args.dir.display());
    if args.open {
        let _ = std::process::Command::new("xdg-open").arg(&url).spawn();
    }
    while !crate::output::interrupted() && server.running() {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    server.stop();
    Ok(())
}

/// Says on standard error that a run's session is partial (its writer died) or has
/// periods that did not read.
fn note_partial(run: &Value, dir: &Path) {
    if run["partial"] == Value::Bool(true) {
        eprintln!(
            "note: {}/session.mcap is partial (its session did not finish): shown up to its last complete record",
            dir.display()
        );
    }
    if let Some(n) = run["series"]["unreadable"].as_u64().filter(|&n| n > 0) {
        eprintln!(
            "note: {}/session.mcap: {n} period(s) did not read as their topics' types and are left out",
            dir.display()
        );
    }
}

/// Rate of live updates (Hz).
const LIVE_RATE_HZ: f64 = 40.0;

/// An observer that paces a run to real time and streams it to the page at
/// [`LIVE_RATE_HZ`], for `simulate --view`.
pub struct LiveObserver<'a> {
    inner: &'a mut dyn Observer,
    live: Live,
    started: std::time::Instant,
    next_send: f64,
    values: Vec<f64>,
    names: Vec<String>,
}

impl<'a> LiveObserver<'a> {
    /// Wraps `inner` (the recorder), streaming to `live`.
    pub fn new(inner: &'a mut dyn Observer, live: Live) -> Self {
        Self {
            inner,
            live,
            started: std::time::Instant::now(),
            next_send: 0.0,
            values: Vec::new(),
            names: Vec::new(),
        }
    }
}

impl Observer for LiveObserver<'_> {
    fn begin(&mut self, info: &RunInfo) -> Result<(), SimError> {
        self.names = timeseries::columns(info.cables)
            .into_iter()
            .map(|c| c.name)
            .collect();
        self.started = std::time::Instant::now();
        self.inner.begin(info)
    }

    fn sample(&mut self, s: &SampleView<'_>) -> Result<(), SimError> {
        self.inner.sample(s)?;
        if s.t >= self.next_send {
            // real time: wait until the wall clock reaches the sample
            let ahead = s.t - self.started.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
            }
            timeseries::values(s, &mut self.values);
            let mut row = serde_json::Map::new();
            for (name, v) in self.names.iter().zip(&self.values) {
                if PAGE_COLUMNS.contains(&name.as_str()) || name.starts_with("tension_cmd_") {
                    row.insert(
                        name.clone(),
                        if v.is_finite() { json!(v) } else { Value::Null },
                    );
                }
            }
            row.insert("supervisor".into(), json!(s.supervisor.name()));
            self.live.send("sample", &Value::Object(row));
            self.next_send = s.t + 1.0 / LIVE_RATE_HZ;
        }
        Ok(())
    }

    fn cycle_done(&mut self, m: &cdpr_sim::metrics::CycleMetrics) {
        self.inner.cycle_done(m);
    }
}

/// Starts the live page server for `simulate --view PORT` and `serve --view PORT`: the port
/// is bound here (an error if it cannot be), so a caller checks it before any work. The
/// returned [`Live`] takes samples without ever blocking; [`Live::finish`] ends the page.
pub fn start_live(port: u16, name: &str, robot: &RobotFile) -> Result<Live> {
    let info = json!({
        "name": name,
        "robot": robot_json(robot),
        "dead_zone_m": cdpr_sim::metrics::DEAD_ZONE_M,
        "live": true,
    });
    let index =
        bytes::Bytes::from(json!({"runs": [name], "table": Value::Null, "live": true}).to_string());
    let run_path = format!("/run/{name}.json");
    let info = bytes::Bytes::from(info.to_string());
    let routes: server::Routes = Arc::new(move |path: &str| match path {
        "/runs.json" => Some(Ok(index.clone())),
        p if p == run_path => Some(Ok(info.clone())),
        _ => None,
    });
    let hub = hub::Hub::new();
    let server = server::Server::bind(
        "127.0.0.1",
        port,
        Arc::new(page(None)),
        routes,
        Some(hub.clone()),
    )?;
    println!("live view at http://{}/?live", server.addr());
    Ok(Live::new(hub, server))
}

#[cfg(test)]
mod tests {
    use super::{base64, session_row};
    use cdpr_io::session_log::{
        ControlTopic, DesiredTopic, MeasurementTopic, SessionPeriod, SupervisorTopic, TensionsTopic,
    };
    use serde_json::json;

    /// After a hold the trajectory's clock lags the session's; the view's cycle is the
    /// session's, as summary.json counts it (v0.2 took the trajectory's, and the two
    /// disagreed on every cycle boundary after a hold).
    #[test]
    fn a_sessions_cycle_is_on_the_session_clock() {
        let zero = [0.0; 3];
        let (t, trajectory_time) = (3.2, 2.9);
        let period = SessionPeriod {
            measurement: MeasurementTopic {
                t,
                sequence: Some(3200),
                pose: Some([f64::NAN, 0.37, 0.31]),
                twist: Some(zero),
                measured_tensions: None,
                lengths: None,
                pose_measured: Some(true),
            },
            desired: DesiredTopic {
                t,
                trajectory_time,
                pose: zero,
                velocity: zero,
                acceleration: zero,
            },
            control: ControlTopic {
                t,
                controlled: true,
                tau0: zero,
                f_hat: zero,
                error: zero,
                error_rate: zero,
                weight_norm: 0.0,
            },
            tensions: TensionsTopic {
                t,
                tensions: vec![30.0; 4],
                saturated: false,
                rate_limited: false,
            },
            supervisor: SupervisorTopic {
                t,
                state: "running".into(),
                tripped: None,
                failed_cables: vec![],
                closure_margin: None,
                wake_us: 1.0,
                compute_us: 2.0,
                round_trip_us: None,
            },
        };
        let row = session_row(&period, 3.0);
        assert_eq!(row["cycle"], json!(2.0));
        // a NaN the robot sent is a gap, not a number JSON cannot carry
        assert_eq!(row["x"], json!(null));
        assert_eq!(row["tension_cmd_4"], json!(30.0));
        // the page reads a session by the names of timeseries.csv: every column the row
        // fills is one of them, but for the link's counters of the live page
        let csv: Vec<String> = cdpr_sim::timeseries::columns(4)
            .into_iter()
            .map(|c| c.name)
            .collect();
        for name in row.keys() {
            assert!(
                csv.contains(name)
                    || ["sequence", "compute_us", "round_trip_us"].contains(&name.as_str()),
                "{name} is not a column of timeseries.csv"
            );
        }
    }

    #[test]
    fn base64_is_rfc_4648() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }
}
