//! The configuration classes `omr.PdAssist` and `omr.Dormancy`, and the keyword arguments of
//! `Controller(...)` turned into omr-core's `Config` (checked by `Config::validate`, a refusal
//! as `ValueError` naming the argument). Add a Python argument of the controller here
//! ([`parse_config`]) and in `Controller.__new__`'s signature (`src/controller.rs`).

use omr_core::nalgebra::{SVector, Vector3};
use omr_core::network::INPUTS;
use omr_core::{Config, ConfigError, Dormancy as CoreDormancy, DtPolicy, FieldValue, PdAssist as CorePd};
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple, PyType};

use crate::convert::{finite_array, type_error, value_error, vec3};
use crate::core::{Dtype, NEURONS};

pub(crate) fn choices() -> String {
    NEURONS.map(|n| n.to_string()).join(", ")
}

pub(crate) fn check_neurons(k: usize) -> PyResult<usize> {
    if NEURONS.contains(&k) {
        Ok(k)
    } else {
        Err(value_error("neurons", format!("{k} is not a supported count; choose one of {}", choices())))
    }
}

pub(crate) fn parse_dtype(s: &str) -> PyResult<Dtype> {
    Dtype::parse(s)
        .ok_or_else(|| value_error("dtype", format!("{s:?} is not supported; use \"float64\" or \"float32\"")))
}

/// A refused configuration as `ValueError` naming the keyword argument.
pub(crate) fn config_error(e: ConfigError) -> PyErr {
    value_error(e.field(), e)
}

/// The parallel PD assist of the learning stage (`tau += beta(t) J^T (kp e + kv de)`,
/// `beta` fading from 1 to 0 over `fade` seconds). Pass it as `Controller(pd=...)`;
/// `pd=None` switches the assist off.
#[pyclass(module = "omr._omr", frozen, eq, from_py_object)]
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PdAssist {
    /// Proportional gain per axis, N/m, N/m, N m/rad. Default (400, 400, 200).
    #[pyo3(get)]
    kp: (f64, f64, f64),
    /// Derivative gain per axis, N/(m/s), N/(m/s), N m/(rad/s). Default (100, 100, 50).
    #[pyo3(get)]
    kv: (f64, f64, f64),
    /// Fade-out time, s. Default 10.
    #[pyo3(get)]
    fade: f64,
}

fn tuple3(v: &Vector3<f64>) -> (f64, f64, f64) {
    (v.x, v.y, v.z)
}

#[pymethods]
impl PdAssist {
    /// Keyword-only; the defaults are omr-core's `PdAssist::default()`.
    #[new]
    #[pyo3(signature = (*, kp=None, kv=None, fade=None))]
    fn new(
        kp: Option<&Bound<'_, PyAny>>,
        kv: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::arg::fade)] fade: Option<f64>,
    ) -> PyResult<Self> {
        let d = CorePd::<f64>::default();
        let kp = kp.map(|o| vec3(o, "kp")).transpose()?.map_or(d.kp, Vector3::from);
        let kv = kv.map(|o| vec3(o, "kv")).transpose()?.map_or(d.kv, Vector3::from);
        let fade = fade.unwrap_or(d.fade);
        let p = Self { kp: tuple3(&kp), kv: tuple3(&kv), fade };
        let cfg = Config { pd: Some(p.core()), ..Config::paper() };
        cfg.validate().map_err(|e| value_error(e.field().trim_start_matches("pd."), e))?;
        Ok(p)
    }

    fn __repr__(&self) -> String {
        format!("PdAssist(kp={:?}, kv={:?}, fade={:?})", self.kp, self.kv, self.fade)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        reduce_kwargs(slf.as_any(), &["kp", "kv", "fade"])
    }
}

impl PdAssist {
    fn core(&self) -> CorePd<f64> {
        CorePd {
            kp: Vector3::new(self.kp.0, self.kp.1, self.kp.2),
            kv: Vector3::new(self.kv.0, self.kv.1, self.kv.2),
            fade: self.fade,
        }
    }
}

/// Pickles a keyword-only class as `_rebuild(cls, {field: obj.field})`.
fn reduce_kwargs<'py>(obj: &Bound<'py, PyAny>, fields: &[&str]) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
    let py = obj.py();
    let kw = PyDict::new(py);
    for f in fields {
        kw.set_item(*f, obj.getattr(*f)?)?;
    }
    let rebuild = py.import("omr._omr")?.getattr("_rebuild")?;
    let args = PyTuple::new(py, [obj.get_type().into_any(), kw.into_any()])?;
    Ok((rebuild, args))
}

/// Calls `cls(**kwargs)`: how keyword-only classes are unpickled.
#[pyfunction]
pub(crate) fn _rebuild<'py>(cls: &Bound<'py, PyType>, kwargs: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
    cls.call((), Some(kwargs))
}

/// Dormant neurons: the hidden layer as a fixed pool in which far neurons sleep (output 0,
/// not updated, weights kept) and wake when the input comes near or is novel. Pass it as
/// `Controller(dormancy=...)`; `dormancy=None` keeps every neuron awake (the plain law).
#[pyclass(module = "omr._omr", frozen, eq, from_py_object)]
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Dormancy {
    /// Activation below which an awake neuron counts as far, in [0, 1). Default 0.35.
    #[pyo3(get)]
    activation_threshold: f64,
    /// Seconds far before a neuron sleeps. Default 0.5.
    #[pyo3(get)]
    sleep_after: f64,
    /// Sleeping neurons tested for waking per step. Default 4.
    #[pyo3(get)]
    wake_checks: usize,
    /// Largest awake activation below which the input is novel, in [0, 1]. Default 0.96.
    #[pyo3(get)]
    novelty_threshold: f64,
    /// Smallest ||s|| at which novelty places a neuron, m/s. Default 0.01.
    #[pyo3(get)]
    s_floor: f64,
    /// A placed neuron's width over the distance to the nearest center. Default 3.
    #[pyo3(get)]
    width_factor: f64,
    /// Smallest width of a placed neuron (scaled input units). Default 0.3.
    #[pyo3(get)]
    min_width: f64,
    /// Largest width of a placed neuron (scaled input units). Default 3.
    #[pyo3(get)]
    max_width: f64,
}

#[pymethods]
impl Dormancy {
    /// Keyword-only; the defaults are omr-core's `Dormancy::default()` (tuned in closed loop).
    #[new]
    #[pyo3(signature = (*, activation_threshold=None, sleep_after=None, wake_checks=None, novelty_threshold=None, s_floor=None, width_factor=None, min_width=None, max_width=None))]
    fn new(
        #[pyo3(from_py_with = crate::convert::arg::activation_threshold)] activation_threshold: Option<f64>,
        #[pyo3(from_py_with = crate::convert::arg::sleep_after)] sleep_after: Option<f64>,
        #[pyo3(from_py_with = crate::convert::arg::wake_checks)] wake_checks: Option<usize>,
        #[pyo3(from_py_with = crate::convert::arg::novelty_threshold)] novelty_threshold: Option<f64>,
        #[pyo3(from_py_with = crate::convert::arg::s_floor)] s_floor: Option<f64>,
        #[pyo3(from_py_with = crate::convert::arg::width_factor)] width_factor: Option<f64>,
        #[pyo3(from_py_with = crate::convert::arg::min_width)] min_width: Option<f64>,
        #[pyo3(from_py_with = crate::convert::arg::max_width)] max_width: Option<f64>,
    ) -> PyResult<Self> {
        let d = CoreDormancy::<f64>::default();
        let s = Self {
            activation_threshold: activation_threshold.unwrap_or(d.activation_threshold),
            sleep_after: sleep_after.unwrap_or(d.sleep_after),
            wake_checks: wake_checks.unwrap_or(d.wake_checks),
            novelty_threshold: novelty_threshold.unwrap_or(d.novelty_threshold),
            s_floor: s_floor.unwrap_or(d.s_floor),
            width_factor: width_factor.unwrap_or(d.width_factor),
            min_width: min_width.unwrap_or(d.min_width),
            max_width: max_width.unwrap_or(d.max_width),
        };
        let cfg = Config { dormancy: Some(s.core()), ..Config::paper() };
        cfg.validate().map_err(|e| match e {
            // Each width is checked on its own first; then their order, naming the one the
            // user wrote (both written: `min_width`).
            ConfigError::AboveOther { .. } if min_width.is_none() => value_error(
                "max_width",
                format!("must be >= min_width (default {:?}), got max_width={:?}", s.min_width, s.max_width),
            ),
            ConfigError::AboveOther { .. } => value_error(
                "min_width",
                format!("must be <= max_width (got min_width={:?}, max_width={:?})", s.min_width, s.max_width),
            ),
            e => value_error(e.field().trim_start_matches("dormancy."), e),
        })?;
        Ok(s)
    }

    fn __repr__(&self) -> String {
        format!(
            "Dormancy(activation_threshold={:?}, sleep_after={:?}, wake_checks={}, novelty_threshold={:?}, s_floor={:?}, width_factor={:?}, min_width={:?}, max_width={:?})",
            self.activation_threshold,
            self.sleep_after,
            self.wake_checks,
            self.novelty_threshold,
            self.s_floor,
            self.width_factor,
            self.min_width,
            self.max_width
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        reduce_kwargs(
            slf.as_any(),
            &[
                "activation_threshold",
                "sleep_after",
                "wake_checks",
                "novelty_threshold",
                "s_floor",
                "width_factor",
                "min_width",
                "max_width",
            ],
        )
    }
}

impl Dormancy {
    fn core(&self) -> CoreDormancy<f64> {
        CoreDormancy {
            activation_threshold: self.activation_threshold,
            sleep_after: self.sleep_after,
            wake_checks: self.wake_checks,
            novelty_threshold: self.novelty_threshold,
            s_floor: self.s_floor,
            width_factor: self.width_factor,
            min_width: self.min_width,
            max_width: self.max_width,
        }
    }
}

/// `pd=` / `dormancy=`: left out (the improved controller's default), `None` (off), or given.
#[derive(Debug)]
pub(crate) enum Part {
    Default,
    Off,
    Given(Py<PyAny>),
}

impl<'a, 'py> FromPyObject<'a, 'py> for Part {
    type Error = PyErr;
    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        Ok(if ob.is_none() { Part::Off } else { Part::Given(ob.to_owned().unbind()) })
    }
}

fn vec_or(o: Option<&Bound<'_, PyAny>>, arg: &str, d: Vector3<f64>) -> PyResult<Vector3<f64>> {
    Ok(match o {
        Some(o) => Vector3::from(vec3(o, arg)?),
        None => d,
    })
}

pub(crate) fn parse_config(
    py: Python<'_>,
    neurons: usize,
    kd: Option<&Bound<'_, PyAny>>,
    lam: Option<&Bound<'_, PyAny>>,
    gamma: Option<&Bound<'_, PyAny>>,
    scalars: [f64; 5],
    input_scale: Option<&Bound<'_, PyAny>>,
    pd: Part,
    dormancy: Part,
    seed: u64,
    dtype: String,
) -> PyResult<(usize, Dtype, Config<f64>)> {
    let k = check_neurons(neurons)?;
    let dtype = parse_dtype(&dtype)?;
    let base = Config::<f64>::paper();
    let [zeta, eps_n, d_b, boundary_layer, w_max] = scalars;
    let scale = match input_scale {
        Some(o) if !o.is_none() => {
            SVector::<f64, INPUTS>::from_column_slice(&finite_array(o, "input_scale", &[INPUTS])?)
        }
        _ => base.input_scale,
    };
    let pd = match pd {
        Part::Default => Some(CorePd::default()),
        Part::Off => None,
        Part::Given(o) => Some(
            o.bind(py).extract::<PdAssist>().map_err(|_| type_error("pd", "expected omr.PdAssist or None"))?.core(),
        ),
    };
    let dormancy = match dormancy {
        Part::Default => Some(CoreDormancy::default()),
        Part::Off => None,
        Part::Given(o) => Some(
            o.bind(py)
                .extract::<Dormancy>()
                .map_err(|_| type_error("dormancy", "expected omr.Dormancy or None"))?
                .core(),
        ),
    };
    let config = Config {
        kd: vec_or(kd, "kd", base.kd)?,
        lam: vec_or(lam, "lam", base.lam)?,
        gamma: vec_or(gamma, "gamma", base.gamma)?,
        zeta,
        eps_n,
        d_b,
        boundary_layer,
        w_max,
        input_scale: scale,
        seed,
        leak_to_prior: true,
        pd,
        dormancy,
        ..base
    };
    config.validate().map_err(config_error)?;
    Ok((k, dtype, config))
}

/// `Controller.config`: `c` as a dict, one entry per field of omr-core's list
/// (`Config::for_each_field`), an option's fields in a dict of their own (None when off).
pub(crate) fn config_dict<'py>(py: Python<'py>, c: &Config<f64>) -> PyResult<Bound<'py, PyDict>> {
    let top = PyDict::new(py);
    let mut err = None;
    c.for_each_field(|path, value| {
        if err.is_some() {
            return;
        }
        let r = (|| -> PyResult<()> {
            let (dict, key) = match path.split_once('.') {
                // An option's field: into its dict, if the option is on.
                Some((option, key)) => match top.get_item(option)? {
                    Some(d) if !d.is_none() => (d.cast_into::<PyDict>()?, key),
                    _ => return Ok(()),
                },
                None => (top.clone(), path),
            };
            let v = match value {
                FieldValue::Reals(&mut [x]) => x.into_bound_py_any(py)?,
                FieldValue::Reals(r) => PyTuple::new(py, r.iter())?.into_any(),
                FieldValue::Seed(s) => s.into_bound_py_any(py)?,
                FieldValue::Count(n) => n.into_bound_py_any(py)?,
                // The presence of an option: its dict, filled by the fields that follow.
                FieldValue::Flag(on) => on.into_bound_py_any(py)?,
                FieldValue::Present(true) => PyDict::new(py).into_any(),
                FieldValue::Present(false) => py.None().into_bound(py),
                FieldValue::Policy(p) => match p {
                    DtPolicy::Clamp => "clamp",
                    DtPolicy::Refuse => "refuse",
                }
                .into_bound_py_any(py)?,
            };
            dict.set_item(key, v)
        })();
        if let Err(e) = r {
            err = Some(e);
        }
    });
    err.map_or(Ok(top), Err)
}
