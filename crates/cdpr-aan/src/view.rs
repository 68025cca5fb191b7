//! The browser view: `cdpr-aan view DIR` serves a page (embedded in the binary, with the
//! vendored uPlot) that animates a run and plots its time series; `--html` writes the page
//! and its data as one file; `simulate --view PORT` streams a run live by server-sent events.
//!
//! The page asks for `/runs.json` (the runs of the folder: one, or the sims of `reproduce`),
//! `/run/<name>.json` (one run, decimated) and, live, `/events`.

use anyhow::{Context, Result, bail};
use cdpr_sim::robot_file::{RobotFile, RobotFileExt};
use cdpr_sim::run::{Observer, RunInfo, SampleView};
use cdpr_sim::{SimError, timeseries};
use clap::Args;
use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};

const PAGE: &str = include_str!("../web/index.html");
const SCRIPT: &str = include_str!("../web/view.js");
const STYLE: &str = include_str!("../web/view.css");
const UPLOT_JS: &str = include_str!("../web/vendor/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../web/vendor/uPlot.min.css");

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

/// The page with its assets inlined (served and written alike); `data` is embedded when given.
fn page(data: Option<&Value>) -> String {
    let embedded = match data {
        // `<` only occurs inside JSON strings, where `\u003c` means the same: no `</script>`
        // or `<!--` in the data can end or bend the script
        Some(v) => format!(
            "<script>window.CDPR_DATA = {};</script>",
            v.to_string().replace('<', "\\u003c")
        ),
        None => String::new(),
    };
    // the data last: nothing in it is taken for a marker
    PAGE.replace("/*STYLE*/", &format!("{UPLOT_CSS}\n{STYLE}"))
        .replace("/*UPLOT*/", UPLOT_JS)
        .replace("/*SCRIPT*/", SCRIPT)
        .replace("<!--DATA-->", &embedded)
}

/// Opens `timeseries.csv` or `timeseries.csv.gz` of `dir`.
fn open_series(dir: &Path) -> Result<Option<Box<dyn BufRead>>> {
    let plain = dir.join("timeseries.csv");
    if plain.is_file() {
        let f = std::fs::File::open(&plain)
            .with_context(|| format!("cannot read {}", plain.display()))?;
        return Ok(Some(Box::new(BufReader::new(f))));
    }
    let gz = dir.join("timeseries.csv.gz");
    if gz.is_file() {
        let f =
            std::fs::File::open(&gz).with_context(|| format!("cannot read {}", gz.display()))?;
        return Ok(Some(Box::new(BufReader::new(
            flate2::read::GzDecoder::new(f),
        ))));
    }
    Ok(None)
}

/// The time series of `dir`, decimated to at most [`MAX_PAGE_SAMPLES`] rows: a map of the
/// page's columns to arrays, with `supervisor` as state names.
fn read_series(dir: &Path) -> Result<Option<Value>> {
    let rows = match open_series(dir)? {
        None => return Ok(None),
        Some(r) => r.lines().count().saturating_sub(1),
    };
    let every = rows.div_ceil(MAX_PAGE_SAMPLES).max(1);
    let Some(mut reader) = open_series(dir)? else {
        return Ok(None);
    };
    let mut header = String::new();
    reader.read_line(&mut header)?;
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
    for (k, line) in reader.lines().enumerate() {
        let line = line.context("cannot read the time series")?;
        if k % every != 0 {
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
        // JSON has no NaN: nulls (the page draws gaps)
        let values: Vec<Value> = col
            .into_iter()
            .map(|v| if v.is_finite() { json!(v) } else { Value::Null })
            .collect();
        map.insert(name, Value::Array(values));
    }
    map.insert("supervisor".into(), json!(states));
    Ok(Some(json!({"every": every, "rows": rows, "columns": map})))
}

/// One period of a `serve` session as a row of the page's columns, from the JSON of its
/// five topics (`commands::hardware::session_topics`); `period` is the gait cycle's (s).
pub fn session_row(topics: &[(&str, Value)], period: f64) -> serde_json::Map<String, Value> {
    let get = |name: &str| {
        topics
            .iter()
            .find(|(t, _)| *t == name)
            .map(|(_, v)| v)
            .unwrap_or(&Value::Null)
    };
    let (m, d, c, ten, sup) = (
        get("/measurement"),
        get("/desired"),
        get("/control"),
        get("/tensions"),
        get("/supervisor"),
    );
    let mut row = serde_json::Map::new();
    let tt = d["trajectory_time"].as_f64().unwrap_or(0.0);
    row.insert("cycle".into(), json!((tt / period + 1e-9).floor() + 1.0));
    row.insert("t".into(), m["t"].clone());
    for (k, axis) in ["x", "y", "phi"].iter().enumerate() {
        row.insert(axis.to_string(), m["pose"][k].clone());
        row.insert(format!("{axis}_d"), d["pose"][k].clone());
        row.insert(format!("e_{axis}"), c["error"][k].clone());
        row.insert(format!("tau0_{axis}"), c["tau0"][k].clone());
        row.insert(format!("fhat_{axis}"), c["f_hat"][k].clone());
    }
    row.insert("w_hat_norm".into(), c["weight_norm"].clone());
    if let Some(ts) = ten["tensions"].as_array() {
        for (i, v) in ts.iter().enumerate() {
            row.insert(format!("tension_cmd_{}", i + 1), v.clone());
        }
    }
    row.insert(
        "saturated".into(),
        json!(u8::from(ten["saturated"].as_bool().unwrap_or(false))),
    );
    row.insert("closure_margin".into(), sup["closure_margin"].clone());
    row.insert("supervisor".into(), sup["state"].clone());
    // the link and timing of the period, for the live page's counters
    row.insert("sequence".into(), m["sequence"].clone());
    row.insert("compute_us".into(), sup["compute_us"].clone());
    row.insert("round_trip_us".into(), sup["round_trip_us"].clone());
    row
}

/// Most bytes of a `session.mcap` the view reads.
const MAX_SESSION_BYTES: u64 = 1 << 30;

/// The time series of a `serve` folder, from `session.mcap`, decimated like [`read_series`].
fn read_session(dir: &Path) -> Result<Option<Value>> {
    let path = dir.join("session.mcap");
    let Ok(meta) = std::fs::metadata(&path) else {
        return Ok(None);
    };
    if meta.len() > MAX_SESSION_BYTES {
        bail!(
            "{}: {} bytes, more than the view reads (1 GB)",
            path.display(),
            meta.len()
        );
    }
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let period = cdpr_sim::Scenario::resolve(&dir.join("scenario.toml").display().to_string())
        .ok()
        .and_then(|s| s.trajectory().ok())
        .map_or(3.0, |t| t.period());
    let mut rows: Vec<serde_json::Map<String, Value>> = Vec::new();
    let mut topics: Vec<(&str, Value)> = Vec::with_capacity(5);
    let stream = mcap::MessageStream::new(&bytes)
        .with_context(|| format!("{} is not an MCAP file", path.display()))?;
    for message in stream {
        let message = message.with_context(|| format!("{}: a damaged record", path.display()))?;
        let topic = match message.channel.topic.as_str() {
            "/measurement" => "/measurement",
            "/desired" => "/desired",
            "/control" => "/control",
            "/tensions" => "/tensions",
            "/supervisor" => "/supervisor",
            _ => continue,
        };
        if topic == "/measurement" && !topics.is_empty() {
            rows.push(session_row(&topics, period));
            topics.clear();
        }
        topics.push((
            topic,
            serde_json::from_slice(&message.data).unwrap_or(Value::Null),
        ));
    }
    if !topics.is_empty() {
        rows.push(session_row(&topics, period));
    }
    let every = rows.len().div_ceil(MAX_PAGE_SAMPLES).max(1);
    let mut columns = serde_json::Map::new();
    for (k, row) in rows.iter().enumerate().filter(|(k, _)| k % every == 0) {
        for (name, v) in row {
            let col = columns
                .entry(name.clone())
                .or_insert_with(|| Value::Array(vec![Value::Null; k / every]));
            if let Value::Array(a) = col {
                a.push(v.clone());
            }
        }
    }
    Ok(Some(
        json!({"every": every, "rows": rows.len(), "columns": columns}),
    ))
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
    let path = dir.join("robot.toml");
    if path.is_file() {
        return RobotFile::load(&path).map_err(Into::into);
    }
    Ok(RobotFile::default())
}

/// One run folder as the page's JSON.
fn run_json(dir: &Path, name: &str) -> Result<Value> {
    let summary: Value = match std::fs::read(dir.join("summary.json")) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .with_context(|| format!("{}: summary.json is not JSON", dir.display()))?,
        Err(_) => Value::Null,
    };
    Ok(json!({
        "name": name,
        "summary": summary,
        "robot": robot_json(&robot_of(dir)?),
        "series": match read_series(dir)? {
            Some(s) => Some(s),
            None => read_session(dir)?,
        },
        "dead_zone_m": cdpr_sim::metrics::DEAD_ZONE_M,
    }))
}

/// A table file of a study folder (`sweep.csv`, `robustness.csv`) as rows of text.
fn study_table(dir: &Path) -> Result<Option<Value>> {
    for name in ["sweep.csv", "robustness.csv"] {
        let path = dir.join(name);
        if let Ok(text) = std::fs::read_to_string(&path) {
            let mut lines = text.lines();
            let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
            let rows: Vec<Vec<&str>> = lines.take(5000).map(|l| l.split(',').collect()).collect();
            return Ok(Some(json!({"file": name, "header": header, "rows": rows})));
        }
    }
    Ok(None)
}

/// The runs of a folder: (name, folder).
type Runs = Vec<(String, PathBuf)>;

/// What a folder holds: its runs and a study table.
fn catalogue(dir: &Path) -> Result<(Runs, Option<Value>)> {
    if !dir.is_dir() {
        bail!(
            "{} is not a folder: give a results folder of simulate, reproduce, sweep or robustness",
            dir.display()
        );
    }
    let mut runs = Vec::new();
    let has_series = |d: &Path| {
        ["timeseries.csv", "timeseries.csv.gz", "session.mcap"]
            .iter()
            .any(|f| d.join(f).is_file())
    };
    if has_series(dir) {
        let name = dir
            .file_name()
            .map_or("run".into(), |n| n.to_string_lossy().into_owned());
        runs.push((name, dir.to_path_buf()));
    } else {
        let mut subs: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("cannot read {}", dir.display()))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir() && has_series(p))
            .collect();
        subs.sort();
        for s in subs {
            let name = s
                .file_name()
                .map_or("run".into(), |n| n.to_string_lossy().into_owned());
            runs.push((name, s));
        }
    }
    let table = study_table(dir)?;
    if runs.is_empty() && table.is_none() {
        bail!(
            "{} holds no time series (timeseries.csv, session.mcap) and no study table: was it made with --summary-only?",
            dir.display()
        );
    }
    Ok((runs, table))
}

/// `cdpr-aan view DIR`.
pub fn view(args: ViewArgs) -> Result<()> {
    let (runs, table) = catalogue(&args.dir)?;
    let index = json!({
        "runs": runs.iter().map(|(n, _)| n).collect::<Vec<_>>(),
        "table": table,
        "folder": args.dir.display().to_string(),
    });
    if let Some(out) = &args.html {
        let mut data = serde_json::Map::new();
        for (name, dir) in &runs {
            data.insert(name.clone(), run_json(dir, name)?);
        }
        let all = json!({"index": index, "runs": data});
        crate::output::write_atomic(out, page(Some(&all)).as_bytes())?;
        println!(
            "{} written (open it in any browser; it needs no network)",
            out.display()
        );
        return Ok(());
    }
    let server = listen(&args.bind, args.port)?;
    let url = format!("http://{}/", server.server_addr());
    println!("view of {} at {url} (Ctrl-C to stop)", args.dir.display());
    if args.open {
        let _ = std::process::Command::new("xdg-open").arg(&url).spawn();
    }
    let runs = Arc::new(runs);
    serve_requests(
        &server,
        &|path| match path {
            "/runs.json" => Some(Ok(("application/json", index.to_string().into_bytes()))),
            p => p
                .strip_prefix("/run/")
                .and_then(|n| n.strip_suffix(".json"))
                .and_then(|n| runs.iter().find(|(name, _)| name == n))
                .map(|(name, dir)| {
                    run_json(dir, name).map(|v| ("application/json", v.to_string().into_bytes()))
                }),
        },
        None,
    );
    Ok(())
}

fn listen(bind: &str, port: u16) -> Result<tiny_http::Server> {
    let addr = format!("{bind}:{port}");
    tiny_http::Server::http(&addr).map_err(|e| anyhow::anyhow!("cannot listen on {addr}: {e}"))
}

type Handler<'a> = dyn Fn(&str) -> Option<Result<(&'static str, Vec<u8>)>> + Sync + 'a;

/// Answers requests until Ctrl-C (or until `live` ends, for a live view): the page and its
/// assets, what `handler` knows, `/events` when `live` is given.
fn serve_requests(server: &tiny_http::Server, handler: &Handler<'_>, live: Option<&Live>) {
    let header = |k: &str, v: &str| tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()).ok();
    loop {
        if crate::output::interrupted() || live.is_some_and(Live::ended) {
            return;
        }
        let request = match server.recv_timeout(std::time::Duration::from_millis(100)) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(_) => return,
        };
        let path = request.url().split('?').next().unwrap_or("/").to_string();
        if path == "/events"
            && let Some(live) = live
        {
            let reader = live.subscribe();
            let mut response = tiny_http::Response::new(
                tiny_http::StatusCode(200),
                Vec::new(),
                reader,
                None,
                None,
            );
            for h in [
                header("Content-Type", "text/event-stream"),
                header("Cache-Control", "no-cache"),
            ]
            .into_iter()
            .flatten()
            {
                response.add_header(h);
            }
            std::thread::spawn(move || {
                let _ = request.respond(response);
            });
            continue;
        }
        let (status, kind, body) = match path.as_str() {
            "/" | "/index.html" => (200, "text/html; charset=utf-8", page(None).into_bytes()),
            p => match handler(p) {
                Some(Ok((kind, body))) => (200, kind, body),
                Some(Err(e)) => (500, "text/plain", format!("{e:#}").into_bytes()),
                None => (404, "text/plain", b"not found".to_vec()),
            },
        };
        let mut response = tiny_http::Response::from_data(body).with_status_code(status);
        if let Some(h) = header("Content-Type", kind) {
            response.add_header(h);
        }
        let _ = request.respond(response);
    }
}

/// The live side of `simulate --view`: samples pushed by the run, fanned out to every
/// `/events` subscriber as server-sent events.
#[derive(Clone, Default)]
pub struct Live {
    subscribers: Arc<Mutex<Vec<mpsc::SyncSender<Vec<u8>>>>>,
    done: Arc<std::sync::atomic::AtomicBool>,
}

impl Live {
    fn subscribe(&self) -> EventStream {
        let (tx, rx) = mpsc::sync_channel(256);
        if let Ok(mut s) = self.subscribers.lock() {
            s.push(tx);
        }
        EventStream {
            rx,
            pending: Vec::new(),
            at: 0,
        }
    }

    fn ended(&self) -> bool {
        self.done.load(std::sync::atomic::Ordering::Relaxed)
            && self.subscribers.lock().map_or(true, |s| s.is_empty())
    }

    /// Sends one event to every subscriber (a slow one misses events, never blocks the run).
    pub fn send(&self, event: &str, data: &Value) {
        let text = format!("event: {event}\ndata: {data}\n\n").into_bytes();
        if let Ok(mut subs) = self.subscribers.lock() {
            subs.retain(|tx| {
                !matches!(
                    tx.try_send(text.clone()),
                    Err(mpsc::TrySendError::Disconnected(_))
                )
            });
        }
    }

    /// The run is over: an `end` event, then the streams close.
    pub fn finish(&self, summary: &Value) {
        self.send("end", summary);
        if let Ok(mut subs) = self.subscribers.lock() {
            subs.clear();
        }
        self.done.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// An `/events` response body: blocks for the next event; ends when the run ends.
struct EventStream {
    rx: mpsc::Receiver<Vec<u8>>,
    pending: Vec<u8>,
    at: usize,
}

impl Read for EventStream {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.at >= self.pending.len() {
            match self.rx.recv() {
                Ok(next) => {
                    self.pending = next;
                    self.at = 0;
                }
                Err(_) => return Ok(0),
            }
        }
        let n = buf.len().min(self.pending.len() - self.at);
        buf[..n].copy_from_slice(&self.pending[self.at..self.at + n]);
        self.at += n;
        Ok(n)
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

/// Starts the live page server for `simulate --view PORT` on a thread; returns the stream
/// handle and the thread (which ends after the run's `end` event has gone out).
pub fn start_live(
    port: u16,
    name: &str,
    robot: &RobotFile,
) -> Result<(Live, std::thread::JoinHandle<()>)> {
    let server = listen("127.0.0.1", port)?;
    let url = format!("http://{}/?live", server.server_addr());
    println!("live view at {url}");
    let live = Live::default();
    let info = json!({
        "name": name,
        "robot": robot_json(robot),
        "dead_zone_m": cdpr_sim::metrics::DEAD_ZONE_M,
        "live": true,
    });
    let index = json!({"runs": [name], "table": Value::Null, "live": true});
    let stream = live.clone();
    let handle = std::thread::spawn(move || {
        let name = info["name"].as_str().unwrap_or_default().to_string();
        serve_requests(
            &server,
            &|path| match path {
                "/runs.json" => Some(Ok(("application/json", index.to_string().into_bytes()))),
                p if p == format!("/run/{name}.json") => {
                    Some(Ok(("application/json", info.to_string().into_bytes())))
                }
                _ => None,
            },
            Some(&stream),
        );
    });
    Ok((live, handle))
}
