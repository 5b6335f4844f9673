//! `omr.Controller`: the class, its construction, properties and persistence. Its hot
//! method `step` (the fast path and the recycled result arrays) is in `src/step.rs` and
//! `src/results.rs`, its keyword arguments in `src/config.rs`.

use numpy::PyArray1;
use omr_core::network::INPUTS;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyType};

use crate::config::{Part, choices, config_error, parse_config};
use crate::convert::{array1, finite_array, matrix, type_error, type_name, value_error};
use crate::core::{AnyController, Out, new_controller};
use crate::fit::Network;
use crate::persist;
use crate::results::Results;

/// The direct adaptive RBF-NN controller (omr-core's `Controller`), `neurons` Gaussian
/// neurons, f64 or f32.
///
/// All parameters are keyword-only. Defaults: the paper's gains (`Config::paper()`), with
/// the improved controller's parallel PD assist (`PdAssist()`) and dormant neurons
/// (`Dormancy()`); `pd=None` / `dormancy=None` switch those off, and with both off `step`
/// is exactly control-law.md. The weights leak toward the prior network (zero for a
/// controller built here, the fitted weights for `Controller.from_network`). The divergence
/// monitor is off.
///
/// Parameters (units; default):
/// - `neurons`: K, one of 25, 50, 100, 200, 400 (25).
/// - `kd`: feedback gain per axis, N/(m/s), N/(m/s), N m/(rad/s) (None: (200, 200, 100)).
/// - `lam`: filtered-error slope per axis, 1/s (None: (0.5, 0.5, 0.5)).
/// - `gamma`: adaptation gain per output (None: (200, 200, 100)).
/// - `zeta`: e-modification leakage, unitless (0.01).
/// - `eps_n`: network error bound of the robust term, N (0.5).
/// - `d_b`: disturbance bound of the robust term, N (5.0).
/// - `boundary_layer`: robust term's boundary layer, m/s (0.05; 0 is the paper's sign term).
/// - `w_max`: bound on ||W||_F, N (inf: none).
/// - `input_scale`: (12,) multipliers of the network input `[dv_r, v_r, v, q]` (None: ones).
/// - `pd`: `PdAssist` or None (`PdAssist()`). `dormancy`: `Dormancy` or None (`Dormancy()`).
/// - `seed`: seed of the random initial centers (0). `dtype`: "float64" or "float32" ("float64").
///
/// Gains `kd`, `lam` (and `PdAssist`'s `kp`, `kv`) are at most 1e9 per axis (omr-core's
/// `GAIN_MAX`). While `simulate(controller=c)`
/// runs, every method and property of `c` raises `omr.BusyError` (a `RuntimeError`).
#[pyclass(module = "omr._omr")]
#[derive(Debug)]
pub(crate) struct Controller {
    pub(crate) core: Box<dyn AnyController>,
    pub(crate) last: Out,
    /// The arrays `step` returns its wrench in, reused when free.
    pub(crate) results: Results,
    /// Number of neurons K (fixed for the object's life, like `dtype`).
    neurons: usize,
    /// "float64" or "float32".
    dtype: &'static str,
}

impl crate::busy::Busy for Controller {}

impl Controller {
    pub(crate) fn from_core(core: Box<dyn AnyController>) -> Self {
        let last = Out { w_norm: core.weight_norm(), awake: core.awake(), ..Out::default() };
        let (neurons, dtype) = (core.neurons(), core.dtype().name());
        Self { core, last, results: Results::default(), neurons, dtype }
    }
}

/// K of a controller (borrowed for reading, [`crate::busy`]).
fn slf_neurons(slf: &Bound<'_, Controller>) -> PyResult<usize> {
    Ok(crate::busy::read(slf)?.neurons)
}

#[pymethods]
impl Controller {
    /// Builds and validates the controller; a bad value raises `ValueError` naming it.
    #[new]
    #[pyo3(signature = (*, neurons=25, kd=None, lam=None, gamma=None, zeta=0.01, eps_n=0.5, d_b=5.0, boundary_layer=0.05, w_max=f64::INFINITY, input_scale=None, pd=Part::Default, dormancy=Part::Default, seed=0, dtype="float64".to_string()), text_signature = "(*, neurons=25, kd=None, lam=None, gamma=None, zeta=0.01, eps_n=0.5, d_b=5.0, boundary_layer=0.05, w_max=..., input_scale=None, pd=..., dormancy=..., seed=0, dtype='float64')")]
    fn new(
        py: Python<'_>,
        #[pyo3(from_py_with = crate::convert::arg::neurons)] neurons: usize,
        kd: Option<&Bound<'_, PyAny>>,
        lam: Option<&Bound<'_, PyAny>>,
        gamma: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = crate::convert::arg::zeta)] zeta: f64,
        #[pyo3(from_py_with = crate::convert::arg::eps_n)] eps_n: f64,
        #[pyo3(from_py_with = crate::convert::arg::d_b)] d_b: f64,
        #[pyo3(from_py_with = crate::convert::arg::boundary_layer)] boundary_layer: f64,
        #[pyo3(from_py_with = crate::convert::arg::w_max)] w_max: f64,
        input_scale: Option<&Bound<'_, PyAny>>,
        pd: Part,
        dormancy: Part,
        #[pyo3(from_py_with = crate::convert::arg::seed)] seed: u64,
        #[pyo3(from_py_with = crate::convert::arg::dtype)] dtype: String,
    ) -> PyResult<Self> {
        let (k, dtype, config) = parse_config(
            py,
            neurons,
            kd,
            lam,
            gamma,
            [zeta, eps_n, d_b, boundary_layer, w_max],
            input_scale,
            pd,
            dormancy,
            seed,
            dtype,
        )?;
        let core = new_controller(dtype, k, &config)
            .ok_or_else(|| value_error("neurons", choices()))?
            .map_err(config_error)?;
        Ok(Self::from_core(core))
    }

    /// A controller built around an offline-fitted network (`omr.fit`): the network is its
    /// prior (NN-A) and the online network's starting point, and the weights leak toward
    /// it. Takes the same keyword arguments as `Controller(...)`; `neurons` and `dtype`
    /// come from the network, and `input_scale` defaults to the one it was fitted with.
    #[classmethod]
    #[pyo3(signature = (network, **kwargs))]
    fn from_network(
        cls: &Bound<'_, PyType>,
        network: &Bound<'_, PyAny>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let py = cls.py();
        let network = network.cast::<Network>().map_err(|_| {
            type_error("network", format!("expected an omr.Network (from omr.fit), got {}", type_name(network)))
        })?;
        let network = network.get();
        let kw = match kwargs {
            Some(k) => k.copy()?,
            None => PyDict::new(py),
        };
        let net = &network.net;
        for (name, have) in [
            ("neurons", net.neurons().into_pyobject(py)?.into_any()),
            ("dtype", net.dtype().name().into_pyobject(py)?.into_any()),
        ] {
            match kw.get_item(name)? {
                Some(given) if !given.eq(&have)? => {
                    return Err(value_error(name, format!("{given} does not match the network's {have}")));
                }
                _ => kw.set_item(name, have)?,
            }
        }
        if kw.get_item("input_scale")?.is_none() {
            kw.set_item("input_scale", array1(py, &network.input_scale))?;
        }
        let plain = cls.call((), Some(&kw))?;
        let plain = plain.cast::<Controller>()?;
        let config = crate::busy::read(plain)?.core.config();
        let core = net.controller(&config).map_err(config_error)?;
        Ok(Self::from_core(core))
    }

    /// Each term of the last step: `tau`, `e`, `de`, `s`, `s_b`, `phi` (K,), `f_hat`
    /// (network term), `feedback`, `robust`, `pd` (arrays), `awake` (int), `w_norm`,
    /// `dt_used` (floats), `flags` (list of fault-flag names).
    #[getter]
    fn diagnostics<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let c = crate::busy::read(slf)?;
        let o = &c.last;
        let d = PyDict::new(py);
        for (k, x) in [
            ("tau", &o.tau),
            ("e", &o.e),
            ("de", &o.de),
            ("s", &o.s),
            ("s_b", &o.s_b),
            ("f_hat", &o.network),
            ("feedback", &o.feedback),
            ("robust", &o.robust),
            ("pd", &o.pd),
        ] {
            d.set_item(k, array1(py, x))?;
        }
        d.set_item("phi", array1(py, &c.core.phi()))?;
        d.set_item("awake", o.awake)?;
        d.set_item("w_norm", o.w_norm)?;
        d.set_item("dt_used", o.dt_used)?;
        let flags = PyList::empty(py);
        for (name, _) in o.faults.iter_names() {
            flags.append(name)?;
        }
        d.set_item("flags", flags)?;
        Ok(d)
    }

    /// The whole configuration, as a new dict keyed by omr-core's field names (its own list
    /// of them, `Config::for_each_field`): per-axis gains and `input_scale` as tuples,
    /// scalars as floats, `seed` and `dormancy.wake_checks` as ints, `dt_policy` as
    /// `"clamp"` or `"refuse"`, `leak_to_prior` as a bool, and `pd`, `divergence`,
    /// `dormancy` as dicts of their fields, or None when off. Values of a float32
    /// controller are its own, widened exactly.
    #[getter]
    fn config<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        crate::config::config_dict(py, &crate::busy::read(slf)?.core.config())
    }

    /// Centers, (K, 12) float64, in scaled input units. Assigning checks shape and
    /// finiteness (`ValueError`, state unchanged).
    #[getter]
    fn get_centers<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        matrix(slf.py(), crate::busy::read(slf)?.core.centers(), INPUTS)
    }

    #[setter]
    fn set_centers(slf: &Bound<'_, Self>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let k = slf_neurons(slf)?;
        let d = finite_array(value, "centers", &[k, INPUTS])?;
        crate::busy::write(slf)?.core.set_centers(&d).map_err(|e| value_error("centers", e))
    }

    /// Widths sigma_i, (K,) float64, each > 0. Assigning checks them (`ValueError`, state
    /// unchanged).
    #[getter]
    fn get_widths<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(array1(slf.py(), &crate::busy::read(slf)?.core.widths()))
    }

    #[setter]
    fn set_widths(slf: &Bound<'_, Self>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let k = slf_neurons(slf)?;
        let d = finite_array(value, "widths", &[k])?;
        crate::busy::write(slf)?.core.set_widths(&d).map_err(|e| value_error("widths", e))
    }

    /// Output weights W, (K, 3) float64. Assigning checks shape, finiteness and
    /// `||W||_F <= w_max` (`ValueError`, state unchanged).
    #[getter]
    fn get_weights<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        matrix(slf.py(), crate::busy::read(slf)?.core.weights(), 3)
    }

    #[setter]
    fn set_weights(slf: &Bound<'_, Self>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let k = slf_neurons(slf)?;
        let d = finite_array(value, "weights", &[k, 3])?;
        crate::busy::write(slf)?.core.set_weights(&d).map_err(|e| value_error("weights", e))
    }

    /// Number of neurons K (fixed for the object's life, like `dtype`).
    #[getter]
    fn neurons(slf: &Bound<'_, Self>) -> PyResult<usize> {
        slf_neurons(slf)
    }

    /// "float64" or "float32".
    #[getter]
    fn dtype(slf: &Bound<'_, Self>) -> PyResult<&'static str> {
        Ok(crate::busy::read(slf)?.dtype)
    }

    /// Awake neurons (K without dormancy).
    #[getter]
    fn awake(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(crate::busy::read(slf)?.core.awake())
    }

    /// Seconds of operation: the sum of the `dt` of accepted steps.
    #[getter]
    fn elapsed(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(crate::busy::read(slf)?.core.elapsed())
    }

    /// Back to the start: the online network becomes the prior again (zero weights on the
    /// initial centers for a controller built with `Controller(...)`), clocks restart.
    fn reset(slf: &Bound<'_, Self>) -> PyResult<()> {
        let mut c = crate::busy::write(slf)?;
        c.core.reset();
        c.last = Out { w_norm: c.core.weight_norm(), awake: c.core.awake(), ..Out::default() };
        Ok(())
    }

    /// The whole controller (configuration and adapted state, omr-core's persistence
    /// format inside, CRC-checked) as bytes; `Controller.from_bytes` rebuilds it.
    fn to_bytes<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyBytes>> {
        let c = crate::busy::read(slf)?;
        let b = persist::encode(c.core.dtype(), c.core.neurons(), &c.core.config(), &c.core.save());
        Ok(PyBytes::new(slf.py(), &b))
    }

    /// Rebuilds a controller from `to_bytes()`; corrupted or foreign data raises
    /// `ValueError` naming `data`.
    #[staticmethod]
    fn from_bytes(#[pyo3(from_py_with = crate::convert::arg::data)] data: Vec<u8>) -> PyResult<Self> {
        let p = persist::decode(&data).map_err(|e| value_error("data", e))?;
        let core = new_controller(p.dtype, p.neurons, &p.config)
            .ok_or_else(|| value_error("data", format!("unsupported neuron count {}", p.neurons)))?
            .map_err(|e| value_error("data", format!("stored configuration refused: {e}")))?;
        let mut c = Self::from_core(core);
        c.core.load(p.state).map_err(|e| value_error("data", format!("stored state refused: {e:?}")))?;
        c.last.w_norm = c.core.weight_norm();
        c.last.awake = c.core.awake();
        Ok(c)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let f = slf.get_type().getattr("from_bytes")?;
        Ok((f, (Self::to_bytes(slf)?,)))
    }

    fn __copy__(slf: &Bound<'_, Self>) -> PyResult<Self> {
        let c = crate::busy::read(slf)?;
        Ok(Self {
            core: c.core.clone_box(),
            last: c.last,
            results: Results::default(),
            neurons: c.neurons,
            dtype: c.dtype,
        })
    }

    fn __deepcopy__(slf: &Bound<'_, Self>, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        Self::__copy__(slf)
    }

    /// Never refused: a busy controller shows as such.
    fn __repr__(slf: &Bound<'_, Self>) -> String {
        match crate::busy::read(slf) {
            Ok(c) => format!("Controller(neurons={}, dtype={:?})", c.core.neurons(), c.core.dtype().name()),
            Err(_) => "<omr.Controller, in use by another call>".into(),
        }
    }
}
