//! `Controller`: the AAN (eq. (10)) or PD-type (eq. (23)) law alone, for a lab's own loop.

use crate::convert::to_toml;
use crate::{Kind, error};
use cdpr_core::controller::{
    self as core, ControlOutput, ControllerState, DesiredState, Measurement,
};
use cdpr_core::math::{Pose, Twist, Wrench};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A dict of TOML keys as a table.
pub(crate) fn table(d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        let value = to_toml(&key, &v)?;
        t.insert(key, value);
    }
    Ok(t)
}

fn vec3(v: [f64; 3]) -> Pose {
    Pose::from(v)
}

/// The controller of docs/model.md: `step` gives the command `tau0` for one control period.
#[pyclass(module = "cdpr_aan")]
pub struct Controller {
    inner: core::Controller,
    last: ControlOutput,
}

#[pymethods]
impl Controller {
    /// A controller from the keys of a scenario's `[controller]` section but
    /// `initial_weights` (a scenario file's default for any key left out: the paper's Table 1
    /// and the 5 ms e_ddot filter), e.g. `Controller({"law": "pd", "kp": [50, 50, 0.2]})`.
    #[new]
    #[pyo3(signature = (config = None))]
    fn new(config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        // the keys of a scenario file's [controller], with its defaults (the paper's Table 1
        // and the 5 ms e_ddot filter); initial weights are set with `restore`
        let config: core::ControllerConfig = match config {
            None => toml::Value::Table(toml::Table::new())
                .try_into()
                .map_err(|e: toml::de::Error| error(Kind::Config, e.message().trim()))?,
            Some(d) => {
                let t = table(d)?;
                if let Some(sentence) = t.keys().find_map(|k| core::moved_key(k)) {
                    return Err(error(
                        Kind::Config,
                        format!("controller config: {sentence}"),
                    ));
                }
                toml::Value::Table(t)
            }
            .try_into()
            .map_err(|e: toml::de::Error| {
                error(
                    Kind::Config,
                    format!("controller config: {}", e.message().trim()),
                )
            })?,
        };
        let inner =
            core::Controller::new(config).map_err(|e| error(Kind::Config, e.to_string()))?;
        Ok(Self {
            inner,
            last: ControlOutput::default(),
        })
    }

    /// One control period of `dt` s: `pose` (m, m, rad) and `twist` (m/s, m/s, rad/s)
    /// measured, `desired` the rows q_d, q_d_dot, q_d_ddot (a `(3, 3)` array or three
    /// triples). Returns `tau0` (N, N, N m), the wrench the cables should apply with the
    /// opposite sign (the distribution takes `tau0`, as in eq. (9)).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        dt: f64,
        pose: [f64; 3],
        twist: [f64; 3],
        desired: [[f64; 3]; 3],
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(error(
                Kind::Config,
                format!("dt = {dt} is invalid: expected a period > 0 s"),
            ));
        }
        let measured = Measurement {
            pose: vec3(pose),
            velocity: Twist::from(twist),
        };
        let desired = DesiredState {
            pose: vec3(desired[0]),
            velocity: Twist::from(desired[1]),
            acceleration: Twist::from(desired[2]),
        };
        self.inner
            .step(dt, &measured, &desired, &mut self.last)
            .map_err(|e| error(Kind::Simulation, e.to_string()))?;
        Ok(PyArray1::from_slice(py, self.last.tau0.as_slice()))
    }

    /// Gives the path-indexed laws (`adaptive`, `error_learning`, `path_tunnel`) one cycle
    /// of the desired path: rows (x, y, phi) (m, m, rad) at evenly spaced times, 8 to
    /// 100000 of them. The paper's laws ignore it.
    fn set_path(&mut self, poses: Vec<[f64; 3]>) -> PyResult<()> {
        let poses: Vec<Pose> = poses.into_iter().map(Pose::from).collect();
        self.inner
            .set_path(&poses)
            .map_err(|e| error(Kind::Config, e.to_string()))
    }

    /// Sets the gravity wrench `G` (N, N, N m) of the body that the laws other than `aan`
    /// and `pd` support (zero until set; a simulation sets its robot's).
    fn set_gravity_wrench(&mut self, gravity: [f64; 3]) {
        self.inner.set_gravity_wrench(Wrench::from(gravity));
    }

    /// The network term `f_hat` (N, N, N m) of the last step.
    #[getter]
    fn f_hat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.last.f_hat.as_slice())
    }

    /// The weights `W`, an `(L, 3)` array: row i holds neuron i's weights on the x, y and
    /// phi outputs (N, N, N m per unit activation). Assigning restores them (projected onto
    /// `|W|_F <= W_max`); save them with `numpy.save`.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        crate::convert::weights_array(self.inner.network().weights()).into_pyarray(py)
    }

    #[setter]
    fn set_weights(&mut self, weights: &Bound<'_, PyAny>) -> PyResult<()> {
        let (rows, _) = crate::robot::rows_of(weights, "weights")?;
        let mut state: ControllerState = self.inner.state();
        state.weights = rows.into_iter().map(Wrench::from).collect();
        self.inner
            .restore(&state)
            .map_err(|e| error(Kind::Config, format!("weights: {e}")))
    }

    /// Number of neurons `L`.
    #[getter]
    fn neurons(&self) -> usize {
        self.inner.config().neurons()
    }

    /// The a priori bound of Remark 5 on `|tau0_i|` (N, N, N m); `None` for the PD-type law.
    #[getter]
    fn command_bound(&self) -> Option<[f64; 3]> {
        self.inner.command_bound().map(Into::into)
    }

    /// Forgets the previous step (the next `e_ddot` is 0); keeps the weights.
    fn reset_history(&mut self) {
        self.inner.reset_history();
    }

    /// Pickles (`copy`, `deepcopy`, `multiprocessing`) through its configuration (as TOML)
    /// and its state: the weights, the previous `e_dot` and the filtered `e_ddot`.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, pyo3::types::PyTuple>)> {
        let py = slf.py();
        let me = slf.borrow();
        let config =
            toml::to_string(me.inner.config()).map_err(|e| error(Kind::Config, e.to_string()))?;
        let state = me.inner.state();
        let weights: Vec<[f64; 3]> = state.weights.iter().map(|w| [w.x, w.y, w.z]).collect();
        let previous: Option<[f64; 3]> = state.previous_error_rate.map(Into::into);
        let filtered: [f64; 3] = state.filtered_error_accel.into();
        let ctor = py
            .import("cdpr_aan._core")?
            .getattr("_controller_from_state")?;
        let args = pyo3::types::PyTuple::new(
            py,
            [
                config.into_pyobject(py)?.into_any(),
                weights.into_pyobject(py)?.into_any(),
                previous.into_pyobject(py)?.into_any(),
                filtered.into_pyobject(py)?.into_any(),
            ],
        )?;
        Ok((ctor, args))
    }
}

/// A controller from its pickled configuration and state (see `Controller.__reduce__`).
#[pyfunction]
pub fn _controller_from_state(
    config: &str,
    weights: Vec<[f64; 3]>,
    previous: Option<[f64; 3]>,
    filtered: [f64; 3],
) -> PyResult<Controller> {
    let config: core::ControllerConfig =
        toml::from_str(config).map_err(|e| error(Kind::Config, e.message().trim()))?;
    let mut inner =
        core::Controller::new(config).map_err(|e| error(Kind::Config, e.to_string()))?;
    inner
        .restore(&ControllerState {
            weights: weights.into_iter().map(Wrench::from).collect(),
            previous_error_rate: previous.map(Twist::from),
            filtered_error_accel: Twist::from(filtered),
            law: Default::default(),
        })
        .map_err(|e| error(Kind::Config, format!("weights: {e}")))?;
    Ok(Controller {
        inner,
        last: ControlOutput::default(),
    })
}
