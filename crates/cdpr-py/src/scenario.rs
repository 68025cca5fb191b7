//! `Scenario`, `simulate`, `simulate_many` and `sweep`: the simulator with its results as
//! Python objects (JSON-shaped dicts like summary.json, numpy arrays like timeseries.csv).

use crate::{Kind, error, sim_error};
use cdpr_core::math::Wrench;
use cdpr_sim::run::{Observer, RunInfo, RunSummary, SampleView, initial_weights, preflight};
use cdpr_sim::{RunOptions, SimError, timeseries};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// A simulation description: a built-in (`sim1`, `sim2`, `sim3`) or a TOML scenario file.
#[pyclass(module = "cdpr_aan", frozen)]
#[derive(Clone)]
pub struct Scenario {
    pub(crate) inner: cdpr_sim::Scenario,
}

#[pymethods]
impl Scenario {
    /// A built-in name or the path of a TOML scenario file (paths inside it are relative
    /// to it).
    #[staticmethod]
    fn load(name_or_path: &str) -> PyResult<Self> {
        cdpr_sim::Scenario::resolve(name_or_path)
            .map(|inner| Self { inner })
            .map_err(sim_error)
    }

    /// A scenario from TOML text; relative paths in it are resolved against `base_dir`.
    #[staticmethod]
    #[pyo3(signature = (text, base_dir = "."))]
    fn from_toml(text: &str, base_dir: &str) -> PyResult<Self> {
        cdpr_sim::Scenario::from_toml(text, "<text>", std::path::Path::new(base_dir))
            .map(|inner| Self { inner })
            .map_err(sim_error)
    }

    /// A copy with dotted keys set, e.g. `{"controller.rho": 0.1, "subject.kind": "able"}`.
    /// The result is validated as a whole; the error names the key.
    fn with_values(&self, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut edits = Vec::with_capacity(values.len());
        for (k, v) in values.iter() {
            let key: String = k.extract()?;
            let value = crate::controller::to_toml(&key, &v)?;
            edits.push((key, value));
        }
        self.inner
            .with_values(&edits)
            .map(|inner| Self { inner })
            .map_err(sim_error)
    }

    /// The scenario as TOML, every key.
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// Its name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Its number of gait cycles.
    #[getter]
    fn cycles(&self) -> u32 {
        self.inner.cycles
    }

    /// The weights it starts from, `(L, 3)` (runs `scenario:NAME` if it names one).
    fn initial_weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let s = self.inner.clone();
        let w = py.detach(move || resolve(&s)).map_err(sim_error)?;
        Ok(weights_array(&w).into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, cycles={})",
            self.inner.name, self.inner.cycles
        )
    }
}

/// The initial weights of `s` as numbers (a file read or another scenario run).
pub(crate) fn resolve(s: &cdpr_sim::Scenario) -> Result<Vec<Wrench>, SimError> {
    initial_weights(s, s.controller.config().neurons(), 0)
}

pub(crate) fn weights_array(w: &[Wrench]) -> Array2<f64> {
    let flat: Vec<f64> = w.iter().flat_map(|r| [r.x, r.y, r.z]).collect();
    Array2::from_shape_vec((w.len(), 3), flat).unwrap_or_else(|_| Array2::zeros((0, 3)))
}

/// Collects the time series column by column.
struct Columns {
    every: u64,
    count: u64,
    columns: Vec<Vec<f64>>,
    supervisor: Vec<&'static str>,
    row: Vec<f64>,
}

impl Observer for Columns {
    fn begin(&mut self, info: &RunInfo) -> Result<(), SimError> {
        let numeric = timeseries::columns(info.cables).len() - 1;
        let rows = (info.total_steps / self.every + 1) as usize;
        self.columns = (0..numeric).map(|_| Vec::with_capacity(rows)).collect();
        self.supervisor.reserve(rows);
        Ok(())
    }

    fn sample(&mut self, s: &SampleView<'_>) -> Result<(), SimError> {
        if self.count % self.every == 0 {
            timeseries::values(s, &mut self.row);
            for (c, v) in self.columns.iter_mut().zip(&self.row) {
                c.push(*v);
            }
            self.supervisor.push(s.supervisor.name());
        }
        self.count += 1;
        Ok(())
    }
}

/// A run's result as the Python layer wants it.
fn run_dict<'py>(
    py: Python<'py>,
    summary: &RunSummary,
    series: Option<Columns>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let json =
        serde_json::to_string(summary).map_err(|e| error(Kind::Simulation, e.to_string()))?;
    d.set_item("summary_json", json)?;
    d.set_item(
        "final_weights",
        weights_array(&summary.final_weights).into_pyarray(py),
    )?;
    if let Some(series) = series {
        let names = timeseries::columns(summary.cables);
        let ts = PyDict::new(py);
        for (col, values) in names.iter().zip(series.columns) {
            let array: Bound<'py, PyArray1<f64>> = values.into_pyarray(py);
            ts.set_item(&col.name, array)?;
        }
        ts.set_item("supervisor", PyList::new(py, series.supervisor)?)?;
        d.set_item("timeseries", ts)?;
    }
    Ok(d)
}

/// Runs one scenario (the GIL released); the result is a dict the Python `Run` wraps.
#[pyfunction]
#[pyo3(signature = (scenario, cycles = None, seed = None, timeseries = true, record_every = 1))]
pub fn simulate<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    cycles: Option<u32>,
    seed: Option<u64>,
    timeseries: bool,
    record_every: u64,
) -> PyResult<Bound<'py, PyDict>> {
    if cycles == Some(0) {
        return Err(error(
            Kind::Config,
            "cycles = 0 is invalid: expected at least 1 gait cycle",
        ));
    }
    if record_every == 0 {
        return Err(error(
            Kind::Config,
            "record_every = 0 is invalid: expected 1 or more",
        ));
    }
    let mut s = scenario.inner.clone();
    if let Some(seed) = seed {
        s.faults.seed = seed;
    }
    let (summary, series) = py
        .detach(move || {
            preflight(&s)?;
            let options = RunOptions {
                cycles,
                initial_weights: Some(resolve(&s)?),
            };
            let mut columns = Columns {
                every: record_every,
                count: 0,
                columns: Vec::new(),
                supervisor: Vec::new(),
                row: Vec::new(),
            };
            let summary = if timeseries {
                cdpr_sim::run(&s, &options, &mut columns)?
            } else {
                cdpr_sim::run(&s, &options, &mut ())?
            };
            Ok::<_, SimError>((summary, timeseries.then_some(columns)))
        })
        .map_err(sim_error)?;
    run_dict(py, &summary, series)
}

/// Runs many scenarios in parallel on `jobs` threads (default: every core), summaries only,
/// with the GIL released. Every scenario is checked, and the initial weights of each
/// distinct `initial_weights` resolved once, before any run.
#[pyfunction]
#[pyo3(signature = (scenarios, cycles = None, jobs = None))]
pub fn simulate_many<'py>(
    py: Python<'py>,
    scenarios: Vec<PyRef<'py, Scenario>>,
    cycles: Option<u32>,
    jobs: Option<usize>,
) -> PyResult<Bound<'py, PyList>> {
    if cycles == Some(0) {
        return Err(error(
            Kind::Config,
            "cycles = 0 is invalid: expected at least 1 gait cycle",
        ));
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = jobs.unwrap_or(cores);
    if !(1..=4 * cores).contains(&threads) {
        return Err(error(
            Kind::Config,
            format!(
                "jobs = {threads} is invalid: expected 1 to {} (4 per core)",
                4 * cores
            ),
        ));
    }
    let list: Vec<cdpr_sim::Scenario> = scenarios.iter().map(|s| s.inner.clone()).collect();
    let summaries = py
        .detach(move || {
            use rayon::prelude::*;
            let mut cache: Vec<((String, std::path::PathBuf), Vec<Wrench>)> = Vec::new();
            let mut runs = Vec::with_capacity(list.len());
            for s in list {
                preflight(&s).map_err(|e| (s.name.clone(), e))?;
                let key = (s.controller.initial_weights.clone(), s.base_dir.clone());
                let w = match cache.iter().find(|(k, _)| *k == key) {
                    Some((_, w)) => w.clone(),
                    None => {
                        let w = resolve(&s).map_err(|e| (s.name.clone(), e))?;
                        cache.push((key, w.clone()));
                        w
                    }
                };
                runs.push((
                    s,
                    RunOptions {
                        cycles,
                        initial_weights: Some(w),
                    },
                ));
            }
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| (String::new(), SimError::Output(e.to_string())))?;
            pool.install(|| {
                runs.par_iter()
                    .map(|(s, o)| cdpr_sim::run(s, o, &mut ()).map_err(|e| (s.name.clone(), e)))
                    .collect::<Result<Vec<_>, _>>()
            })
        })
        .map_err(|(name, e)| {
            let kind = match e {
                SimError::File { .. } | SimError::UnknownScenario(_) => Kind::File,
                _ => Kind::Config,
            };
            error(kind, format!("scenario `{name}`: {e}"))
        })?;
    let out = PyList::empty(py);
    for s in &summaries {
        out.append(run_dict(py, s, None)?)?;
    }
    Ok(out)
}

/// A sweep like `cdpr-aan sweep`: `params` as `"key=start:stop:count"` strings (cartesian
/// product), both laws when `compare_law`. Returns one dict per point: `values` (key to
/// value), `law`, and `metrics` (the last cycle's, as in summary.json) or `error`.
#[pyfunction]
#[pyo3(signature = (scenario, params, compare_law = false, cycles = None))]
pub fn sweep<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    params: Vec<String>,
    compare_law: bool,
    cycles: Option<u32>,
) -> PyResult<Bound<'py, PyList>> {
    let ranges = params
        .iter()
        .map(|p| cdpr_sim::sweep::ParamRange::parse(p))
        .collect::<Result<Vec<_>, _>>()
        .map_err(sim_error)?;
    let size = cdpr_sim::sweep::size(&ranges, compare_law);
    if size > 100_000 {
        return Err(error(
            Kind::Config,
            format!("the sweep has {size} points, more than the 100000 allowed"),
        ));
    }
    let base = scenario.inner.clone();
    let points = py
        .detach(move || {
            preflight(&base)?;
            let reshapes = ranges.iter().any(|p| {
                p.key.starts_with("controller.neurons") || p.key.starts_with("controller.centre")
            });
            let options = RunOptions {
                cycles,
                initial_weights: if reshapes {
                    None
                } else {
                    Some(resolve(&base)?)
                },
            };
            cdpr_sim::sweep::sweep(&base, &ranges, compare_law, &options, &|| {})
        })
        .map_err(sim_error)?;
    let json =
        serde_json::to_string(&points).map_err(|e| error(Kind::Simulation, e.to_string()))?;
    let parsed = py.import("json")?.call_method1("loads", (json,))?;
    Ok(parsed.cast_into::<PyList>()?)
}

/// The time-series columns for a robot of `cables` cables: `(name, unit, description)`.
#[pyfunction]
pub fn timeseries_columns(cables: usize) -> Vec<(String, String, String)> {
    timeseries::columns(cables)
        .into_iter()
        .map(|c| (c.name, c.unit.to_string(), c.description))
        .collect()
}
