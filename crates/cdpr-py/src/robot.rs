//! `Robot`: a robot file, its kinematics and tension distribution over many poses.

use crate::{Kind, error, sim_error};
use cdpr_core::closure::{CableSet, TensionFactor};
use cdpr_core::math::{Pose, Real, Wrench};
use cdpr_core::tension::{TensionMethod, distribute};
use cdpr_sim::robot_file::{RobotFile, RobotFileExt};
use cdpr_sim::with_cables;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A planar cable-driven parallel robot (4 to 8 cables), SI units.
#[pyclass(module = "cdpr_aan", frozen)]
#[derive(Clone)]
pub struct Robot {
    pub(crate) file: RobotFile,
}

/// Any array-like of numbers (a list, a numpy array of any float or int dtype) as a
/// float64 array, refusing what numpy cannot convert with a sentence naming `what`.
pub(crate) fn float_array<'py>(a: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyAny>> {
    let py = a.py();
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    np.call_method("asarray", (a,), Some(&kwargs)).map_err(|e| {
        error(
            Kind::Config,
            format!(
                "{what} must be numbers (an array or a list): {}",
                e.value(py)
            ),
        )
    })
}

/// An `(k, 3)` or `(3,)` array-like as rows, and whether it was one row `(3,)`; other
/// shapes are refused with a sentence.
pub(crate) fn rows_of(a: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<[f64; 3]>, bool)> {
    let arr = float_array(a, what)?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    let bad = || {
        error(
            Kind::Config,
            format!(
                "{what} must have shape (k, 3) or (3,), not {shape:?}: one row x, y, phi per row"
            ),
        )
    };
    match shape.as_slice() {
        [3] => {
            let v: [f64; 3] = arr.extract()?;
            Ok((vec![v], true))
        }
        [_, 3] => {
            let a2 = arr.cast_into::<numpy::PyArray2<f64>>().map_err(|_| bad())?;
            let ro = a2.readonly();
            Ok((rows3(&ro, what)?, false))
        }
        _ => Err(bad()),
    }
}

/// An `(k, 3)` float64 array as rows, refusing other shapes with a sentence.
pub(crate) fn rows3(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    let view = a.as_array();
    if view.ncols() != 3 {
        return Err(error(
            Kind::Config,
            format!(
                "{what} must have shape (k, 3), not (k, {}): one row x, y, phi per pose",
                view.ncols()
            ),
        ));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect())
}

/// A path from a `str` or an `os.PathLike` (`pathlib.Path`).
pub(crate) fn path_of(p: &Bound<'_, PyAny>) -> PyResult<std::path::PathBuf> {
    let py = p.py();
    let s = py.import("os")?.call_method1("fspath", (p,))?;
    s.extract::<std::path::PathBuf>().map_err(|_| {
        error(
            Kind::Config,
            "a path must be a str or an os.PathLike of one",
        )
    })
}

pub(crate) fn method(name: &str, cables: usize) -> PyResult<TensionMethod> {
    match TensionMethod::from_name(name) {
        Some(TensionMethod::Paper) if cables != 4 => Err(error(
            Kind::Config,
            format!(
                "method \"paper\" needs exactly 4 cables, the robot has {cables}: use \"bounded\""
            ),
        )),
        Some(m) => Ok(m),
        None => Err(error(
            Kind::Config,
            format!("method {name:?} is invalid: expected \"bounded\" or \"paper\""),
        )),
    }
}

impl Robot {
    fn checked(file: RobotFile) -> PyResult<Self> {
        with_cables!(file.cables.len(), N => file.build::<N>().map(|_| ()).map_err(cdpr_sim::SimError::from)).map_err(sim_error)?;
        Ok(Self { file })
    }
}

#[pymethods]
impl Robot {
    /// The robot of the paper (4 cables, docs/scenarios.md section 1).
    #[staticmethod]
    fn paper() -> Self {
        Self {
            file: RobotFile::default(),
        }
    }

    /// A robot from its TOML file (a `str` or `os.PathLike`).
    #[staticmethod]
    fn load(path: &Bound<'_, PyAny>) -> PyResult<Self> {
        let path = path_of(path)?;
        let file = RobotFile::load(&path).map_err(sim_error)?;
        Self::checked(file)
    }

    /// A robot from TOML text (`cdpr-aan robot` prints one; [`Robot.load`] reads a file).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        let file = RobotFile::from_toml(text, "<text>").map_err(|e| {
            let hint = if !text.contains('\n') && std::path::Path::new(text).is_file() {
                " (this is the name of a file: read it with Robot.load)"
            } else {
                ""
            };
            error(Kind::Config, format!("{e}{hint}"))
        })?;
        Self::checked(file)
    }

    /// Pickles through its TOML text.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = slf.get_type().getattr("from_toml")?;
        Ok((ctor, (slf.get().file.to_commented_toml(),)))
    }

    /// The robot as commented TOML (reads back exactly).
    fn to_toml(&self) -> String {
        self.file.to_commented_toml()
    }

    /// Number of cables.
    #[getter]
    fn cables(&self) -> usize {
        self.file.cables.len()
    }

    /// `(tau_min, tau_max)` in N.
    #[getter]
    fn tension_limits(&self) -> (f64, f64) {
        (self.file.tension_min, self.file.tension_max)
    }

    /// Body mass (kg).
    #[getter]
    fn mass(&self) -> f64 {
        self.file.mass
    }

    /// Kinematics at each row `x, y, phi` (m, m, rad) of `poses`, an `(k, 3)` array:
    /// a dict with `lengths` `(k, N)` (m), `jacobians` `(k, N, 3)` (`l_dot = J q_dot`) and
    /// `closure_margin` `(k,)` (tension factor; <= 0 outside the wrench-closure workspace).
    /// Rows where a cable has zero length or the pose is not finite are NaN. With
    /// `jacobians=False` the Jacobians (three quarters of the output's memory) are left out.
    #[pyo3(signature = (poses, jacobians = true))]
    fn kinematics<'py>(
        &self,
        py: Python<'py>,
        poses: &Bound<'py, PyAny>,
        jacobians: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let want_jacobians = jacobians;
        let arr = crate::robot::float_array(poses, "poses")?;
        let single = arr.getattr("ndim")?.extract::<usize>()? == 1;
        let arr = if single {
            arr.call_method1("reshape", ((1, -1),))?
        } else {
            arr
        };
        let arr = arr
            .cast_into::<PyArray2<f64>>()
            .map_err(|_| error(Kind::Config, "poses must have shape (k, 3) or (3,)"))?;
        let poses: PyReadonlyArray2<'py, f64> = arr.readonly();
        let view = poses.as_array();
        if view.ncols() != 3 {
            return Err(error(
                Kind::Config,
                format!(
                    "poses must have shape (k, 3) or (3,), not (k, {})",
                    view.ncols()
                ),
            ));
        }
        let n = self.cables();
        let file = self.file.clone();
        let (lengths, jacobians, margins) = py
            .detach(move || {
                with_cables!(n, N => {
                    let robot = file.build::<N>()?;
                    let k = view.nrows();
                    // written once each, in order (no NaN prefill: 1e6 poses are 130 MB)
                    let mut lengths = Vec::with_capacity(k * N);
                    let mut jac = Vec::with_capacity(if want_jacobians { k * N * 3 } else { 0 });
                    let mut margin = Vec::with_capacity(k);
                    let mut factor = TensionFactor::new();
                    // read in place: no copy of the input
                    for p in view.rows() {
                        match robot.kinematics(&Pose::new(p[0], p[1], p[2])) {
                            Ok(kin) => {
                                lengths.extend_from_slice(kin.lengths.as_slice());
                                if want_jacobians {
                                    for i in 0..N {
                                        jac.extend_from_slice(&[kin.jacobian[(i, 0)], kin.jacobian[(i, 1)], kin.jacobian[(i, 2)]]);
                                    }
                                }
                                margin.push(factor.compute(&kin, CableSet::EMPTY).unwrap_or(Real::NEG_INFINITY));
                            }
                            Err(_) => {
                                lengths.extend(std::iter::repeat_n(Real::NAN, N));
                                if want_jacobians {
                                    jac.extend(std::iter::repeat_n(Real::NAN, 3 * N));
                                }
                                margin.push(Real::NAN);
                            }
                        }
                    }
                    Ok::<_, cdpr_sim::SimError>((
                        Array2::from_shape_vec((k, N), lengths),
                        Array3::from_shape_vec((if want_jacobians { k } else { 0 }, N, 3), jac),
                        Array1::from_vec(margin),
                    ))
                })
            })
            .map_err(sim_error)?;
        let shape = |e: numpy::ndarray::ShapeError| error(Kind::Config, e.to_string());
        let out = PyDict::new(py);
        let lengths: Bound<'py, PyArray2<f64>> = lengths.map_err(shape)?.into_pyarray(py);
        let jacobians: Bound<'py, PyArray3<f64>> = jacobians.map_err(shape)?.into_pyarray(py);
        let margins: Bound<'py, PyArray1<f64>> = margins.into_pyarray(py);
        if single {
            // one pose in, one result out: the first row of each
            out.set_item("lengths", lengths.get_item(0)?)?;
            if want_jacobians {
                out.set_item("jacobians", jacobians.get_item(0)?)?;
            }
            out.set_item("closure_margin", margins.get_item(0)?)?;
            return Ok(out);
        }
        out.set_item("lengths", lengths)?;
        if want_jacobians {
            out.set_item("jacobians", jacobians)?;
        }
        out.set_item("closure_margin", margins)?;
        Ok(out)
    }

    /// Tensions `(k, N)` (N) with which the cables apply each row of `wrenches` (N, N, N m)
    /// at each row of `poses` (both `(k, 3)`), within the tension limits. `method`:
    /// `"bounded"` (exact limits, least norm; default) or `"paper"` (eq. (9), 4 cables).
    /// Rows with no admissible tensions are NaN; with `"paper"`, a solution clamped at a
    /// limit is returned clamped (as the controller would send it). To hold the body still,
    /// the wrench is `(0, m g, 0)`.
    #[pyo3(signature = (poses, wrenches, method = "bounded"))]
    fn tensions<'py>(
        &self,
        py: Python<'py>,
        poses: &Bound<'py, PyAny>,
        wrenches: &Bound<'py, PyAny>,
        method: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (poses, one_pose) = rows_of(poses, "poses")?;
        let (wrenches, one_wrench) = rows_of(wrenches, "wrenches")?;
        let single = one_pose && one_wrench;
        if poses.len() != wrenches.len() {
            return Err(error(
                Kind::Config,
                format!(
                    "poses has {} rows and wrenches {}: give one wrench per pose",
                    poses.len(),
                    wrenches.len()
                ),
            ));
        }
        let n = self.cables();
        let method = self::method(method, n)?;
        let file = self.file.clone();
        let tensions = py
            .detach(move || {
                with_cables!(n, N => {
                    let robot = file.build::<N>()?;
                    let mut out = vec![Real::NAN; poses.len() * N];
                    for (r, (p, w)) in poses.iter().zip(&wrenches).enumerate() {
                        let Ok(kin) = robot.kinematics(&Pose::from(*p)) else { continue };
                        let tau0 = -Wrench::from(*w);
                        if let Ok(sol) = distribute(&kin, &tau0, robot.tension_min, robot.tension_max, method) {
                            out[r * N..(r + 1) * N].copy_from_slice(sol.tensions.as_slice());
                        }
                    }
                    Ok::<_, cdpr_sim::SimError>(Array2::from_shape_vec((poses.len(), N), out))
                })
            })
            .map_err(sim_error)?;
        let out = tensions
            .map_err(|e| error(Kind::Config, e.to_string()))?
            .into_pyarray(py)
            .into_any();
        if single { out.get_item(0) } else { Ok(out) }
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot({:?}, cables={}, mass={} kg)",
            self.file.name,
            self.file.cables.len(),
            self.file.mass
        )
    }
}
