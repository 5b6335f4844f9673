//! `omr.fit` (omr-core's offline fit of the network) and its result `omr.Network`.

use numpy::PyArray1;
use omr_core::fit::{CenterInit, FitOptions, WidthInit};
use omr_core::nalgebra::SVector;
use omr_core::network::INPUTS;
use pyo3::prelude::*;

use crate::config::{check_neurons, choices, parse_dtype};
use crate::convert::{array1, finite_array, matrix, value_error};
use crate::core::{AnyNetwork, fit_network};
use crate::error::OmrError;

/// An RBF network fitted offline by `omr.fit` (the paper's RBF-NN-A), with the fit's report.
/// Build a controller around it with `Controller.from_network(network, ...)`.
#[pyclass(module = "omr._omr", frozen)]
#[derive(Debug)]
pub(crate) struct Network {
    pub(crate) net: Box<dyn AnyNetwork>,
    pub(crate) input_scale: Vec<f64>,
    /// Number of neurons K.
    #[pyo3(get)]
    neurons: usize,
    /// "float64" or "float32".
    #[pyo3(get)]
    dtype: &'static str,
    /// Normalized error of the least-squares weights (epoch 0).
    #[pyo3(get)]
    least_squares_error: f64,
    /// Normalized error at the end.
    #[pyo3(get)]
    final_error: f64,
    /// Gradient-refinement epochs run.
    #[pyo3(get)]
    epochs: usize,
    /// True if `final_error <= target_error`.
    #[pyo3(get)]
    converged: bool,
    /// Normalized error after every epoch, starting with the least-squares fit.
    #[pyo3(get)]
    errors: Vec<f64>,
}

#[pymethods]
impl Network {
    /// Centers, (K, 12) float64, scaled input units.
    #[getter]
    fn centers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        matrix(py, self.net.centers(), INPUTS)
    }

    /// Widths, (K,) float64.
    #[getter]
    fn widths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.net.widths())
    }

    /// Output weights, (K, 3) float64.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        matrix(py, self.net.weights(), 3)
    }

    /// The input scale the network was fitted with, (12,) float64.
    #[getter]
    fn input_scale<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, &self.input_scale)
    }

    fn __repr__(&self) -> String {
        format!("Network(neurons={}, final_error={:?}, epochs={})", self.net.neurons(), self.final_error, self.epochs)
    }
}

/// Fits a network to inverse-dynamics samples offline (omr-core's `fit`): `X` (N, 12) raw
/// network inputs `[dv_r, v_r, v, q]` per sample, `tau` (N, 3) the wrenches. Centers:
/// `centers="random"` (uniform in `[-center_range, center_range]`, the paper) or
/// `"kmeans"` (k-means++ and `kmeans_iterations` Lloyd steps); widths: `width` for all
/// (the paper: 1), or `width_factor` times the distance to the nearest other center; then
/// ridge least squares and gradient refinement (`learning_rate`, `max_epochs`,
/// `target_error`: the paper's 0.3, 300, 0.01). `kmeans_iterations` and `max_epochs` are
/// at most 1 000 000. Runs without the GIL; Ctrl-C (on the main thread) stops it between
/// iterations with `KeyboardInterrupt`. Huge or tiny targets are scaled internally; data
/// so large that the network would overflow raises `ValueError` naming `X` or `tau`.
#[pyfunction]
#[pyo3(signature = (X, tau, *, neurons=25, dtype="float64".to_string(), centers="random".to_string(), seed=0, center_range=1.0, kmeans_iterations=10, width=1.0, width_factor=None, input_scale=None, ridge=1e-6, learning_rate=0.3, max_epochs=300, target_error=0.01), text_signature = "(X, tau, *, neurons=25, dtype='float64', centers='random', seed=0, center_range=1.0, kmeans_iterations=10, width=1.0, width_factor=None, input_scale=None, ridge=1e-06, learning_rate=0.3, max_epochs=300, target_error=0.01)")]
#[allow(non_snake_case)]
pub(crate) fn fit(
    py: Python<'_>,
    X: &Bound<'_, PyAny>,
    tau: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = crate::convert::arg::neurons)] neurons: usize,
    #[pyo3(from_py_with = crate::convert::arg::dtype)] dtype: String,
    #[pyo3(from_py_with = crate::convert::arg::centers)] centers: String,
    #[pyo3(from_py_with = crate::convert::arg::seed)] seed: u64,
    #[pyo3(from_py_with = crate::convert::arg::center_range)] center_range: f64,
    #[pyo3(from_py_with = crate::convert::arg::kmeans_iterations)] kmeans_iterations: usize,
    #[pyo3(from_py_with = crate::convert::arg::width)] width: f64,
    #[pyo3(from_py_with = crate::convert::arg::width_factor)] width_factor: Option<f64>,
    input_scale: Option<&Bound<'_, PyAny>>,
    #[pyo3(from_py_with = crate::convert::arg::ridge)] ridge: f64,
    #[pyo3(from_py_with = crate::convert::arg::learning_rate)] learning_rate: f64,
    #[pyo3(from_py_with = crate::convert::arg::max_epochs)] max_epochs: usize,
    #[pyo3(from_py_with = crate::convert::arg::target_error)] target_error: f64,
) -> PyResult<Network> {
    let k = check_neurons(neurons)?;
    let dtype = parse_dtype(&dtype)?;
    for (name, n) in [("kmeans_iterations", kmeans_iterations), ("max_epochs", max_epochs)] {
        if n > MAX_ITERATIONS {
            return Err(value_error(name, format!("{n} is above the limit of {MAX_ITERATIONS}")));
        }
    }
    let (xd, xs) = crate::convert::array(X, "X")?;
    let n = match xs[..] {
        [n, INPUTS] if n > 0 => n,
        _ => {
            return Err(value_error(
                "X",
                format!("expected shape (N, 12) with N >= 1, got {}", crate::convert::fmt_shape(&xs)),
            ));
        }
    };
    crate::convert::check_finite(&xd, "X", &xs)?;
    let (td, ts) = crate::convert::array(tau, "tau")?;
    match ts[..] {
        [m, 3] if m != n => {
            return Err(value_error("tau", format!("has {m} rows but X has {n}: one target row per sample row")));
        }
        [_, 3] => crate::convert::check_finite(&td, "tau", &ts)?,
        _ => {
            return Err(value_error(
                "tau",
                format!("expected shape ({n}, 3) (one row per row of X), got {}", crate::convert::fmt_shape(&ts)),
            ));
        }
    }
    let scale = match input_scale {
        Some(o) => finite_array(o, "input_scale", &[INPUTS])?,
        None => vec![1.0; INPUTS],
    };
    let centers = match &*centers {
        "random" => CenterInit::Random { seed, range: center_range },
        "kmeans" => CenterInit::KMeansPlusPlus { seed, iterations: kmeans_iterations },
        other => return Err(value_error("centers", format!("{other:?}: use \"random\" or \"kmeans\""))),
    };
    let widths = match width_factor {
        Some(factor) => WidthInit::NearestCenter { factor },
        None => WidthInit::Fixed(width),
    };
    let opts = FitOptions {
        centers,
        widths,
        input_scale: SVector::from_column_slice(&scale),
        ridge,
        learning_rate,
        max_epochs,
        target_error,
    };
    // Rows of the checked (n, 12) and (n, 3) arrays (exact chunks: every conversion succeeds).
    let x: Vec<[f64; INPUTS]> = xd
        .chunks_exact(INPUTS)
        .map(<[f64; INPUTS]>::try_from)
        .collect::<Result<_, _>>()
        .map_err(|_| value_error("X", "rows of 12 entries expected"))?;
    let t: Vec<[f64; 3]> = td
        .chunks_exact(3)
        .map(<[f64; 3]>::try_from)
        .collect::<Result<_, _>>()
        .map_err(|_| value_error("tau", "rows of 3 entries expected"))?;
    let mut errors = Vec::new();
    let (mut check, mut interrupted) = (crate::interrupt::Interrupt::new(), None);
    let r = py.detach(|| {
        let mut keep_going = crate::interrupt::keep_going(&mut check, &mut interrupted);
        fit_network(dtype, k, &x, &t, &opts, &mut errors, &mut keep_going)
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    let (net, report) = match r {
        None => return Err(value_error("neurons", choices())),
        Some(Err(omr_core::fit::FitError::BadOption { field })) => {
            let arg = match field {
                "centers" => "center_range",
                "widths" => {
                    if width_factor.is_some() {
                        "width_factor"
                    } else {
                        "width"
                    }
                }
                f => f,
            };
            let accepted = match arg {
                "ridge" | "width_factor" => "must be finite and > 0",
                "width" => "must be finite and > 0, with 1 / (2 width^2) finite and > 0 (about 5e-155 to 9e153)",
                "center_range" | "learning_rate" | "target_error" => "must be finite and >= 0",
                "input_scale" => "every entry must be finite and >= 0",
                _ => "out of range",
            };
            let value = match arg {
                "ridge" => format!(", got {ridge}"),
                "width_factor" => format!(", got {}", width_factor.unwrap_or(f64::NAN)),
                "width" => format!(", got {width}"),
                "center_range" => format!(", got {center_range}"),
                "learning_rate" => format!(", got {learning_rate}"),
                "target_error" => format!(", got {target_error}"),
                _ => String::new(),
            };
            return Err(value_error(arg, format!("{accepted}{value}")));
        }
        Some(Err(omr_core::fit::FitError::NotFinite { index })) => {
            return Err(value_error("X", format!("sample {index} is not finite")));
        }
        Some(Err(omr_core::fit::FitError::Overflow { what })) => {
            let (arg, what) = if what == "x" { ("X", "inputs (times input_scale)") } else { ("tau", "targets") };
            return Err(value_error(
                arg,
                format!(
                    "{what} so large that the fitted network would overflow the float range (|values| up to about \
                     1e300 fit; finite values nearer 1.8e308 may not); scale the data down"
                ),
            ));
        }
        Some(Err(e)) => return Err(OmrError::new_err(format!("fit failed: {e}"))),
        Some(Ok(x)) => x,
    };
    Ok(Network {
        neurons: net.neurons(),
        dtype: net.dtype().name(),
        net,
        input_scale: scale,
        least_squares_error: report.least_squares_error,
        final_error: report.final_error,
        epochs: report.epochs,
        converged: report.converged,
        errors,
    })
}

/// Largest `kmeans_iterations` and `max_epochs` `fit` takes: far above what a fit needs
/// (Lloyd settles in tens of iterations, the paper refines for 300 epochs); a larger count
/// is a mistake, refused up front.
pub(crate) const MAX_ITERATIONS: usize = 1_000_000;
