//! `omr.Controller`, `omr.PdAssist`, `omr.Dormancy`, `omr.Network` and `omr.fit`.

use numpy::{PyArray1, PyArrayMethods};
use omr_core::fit::{CentreInit, FitOptions, WidthInit};
use omr_core::nalgebra::{SVector, Vector3};
use omr_core::network::INPUTS;
use omr_core::{Config, ConfigError, Dormancy as CoreDormancy, Input, PdAssist as CorePd};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple, PyType};

use crate::OmrError;
use crate::blob;
use crate::convert::{finite_array, positive, type_error, type_name, value_error, vec3};
use crate::core::{AnyController, AnyNetwork, Dtype, NEURONS, Out, fit_network, new_controller};
use crate::fastcall::{self, FastMethod, Signature};

fn choices() -> String {
    NEURONS.map(|n| n.to_string()).join(", ")
}

fn check_neurons(k: usize) -> PyResult<usize> {
    if NEURONS.contains(&k) {
        Ok(k)
    } else {
        Err(value_error("neurons", format!("{k} is not a supported count; choose one of {}", choices())))
    }
}

fn parse_dtype(s: &str) -> PyResult<Dtype> {
    Dtype::parse(s)
        .ok_or_else(|| value_error("dtype", format!("{s:?} is not supported; use \"float64\" or \"float32\"")))
}

/// A refused configuration as `ValueError` naming the keyword argument.
fn config_error(e: ConfigError) -> PyErr {
    value_error(e.field(), e)
}

fn array1<'py>(py: Python<'py>, d: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, d)
}

fn matrix<'py>(py: Python<'py>, d: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let rows = d.len() / cols;
    Ok(PyArray1::from_vec(py, d).reshape([rows, cols])?.into_any())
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
    /// A placed neuron's width over the distance to the nearest centre. Default 3.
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
/// - `seed`: seed of the random initial centres (0). `dtype`: "float64" or "float32" ("float64").
///
/// Gains `kd`, `lam` (and `PdAssist`'s `kp`, `kv`) are at most 1e9 per axis (omr-core's
/// `GAIN_MAX`). While `simulate(controller=c)`
/// runs, every method and property of `c` raises `omr.BusyError` (a `RuntimeError`).
#[pyclass(module = "omr._omr")]
#[derive(Debug)]
pub(crate) struct Controller {
    pub(crate) core: Box<dyn AnyController>,
    last: Out,
    /// The arrays `step` returns its wrench in, reused when free.
    results: Results,
    /// Number of neurons K (fixed for the object's life, like `dtype`).
    neurons: usize,
    /// "float64" or "float32".
    dtype: &'static str,
}

impl crate::busy::Busy for Controller {}

fn vec_or(o: Option<&Bound<'_, PyAny>>, arg: &str, d: Vector3<f64>) -> PyResult<Vector3<f64>> {
    Ok(match o {
        Some(o) => Vector3::from(vec3(o, arg)?),
        None => d,
    })
}

impl Controller {
    pub(crate) fn from_core(core: Box<dyn AnyController>) -> Self {
        let last = Out { w_norm: frobenius(&core.weights()), awake: core.awake(), ..Out::default() };
        let (neurons, dtype) = (core.neurons(), core.dtype().name());
        Self { core, last, results: Results::default(), neurons, dtype }
    }
}

/// The five vectors of a step, each checked (shape, finite) with its argument named.
#[inline(always)]
fn step_input(a: [&Bound<'_, PyAny>; 5]) -> PyResult<Input<f64>> {
    if let Some([q, v, q_d, dq_d, ddq_d]) = crate::convert::vectors_fast(a) {
        return Ok(Input { q: q.into(), v: v.into(), q_d: q_d.into(), dq_d: dq_d.into(), ddq_d: ddq_d.into() });
    }
    let [q, v, q_d, dq_d, ddq_d] = a;
    Ok(Input {
        q: vec3(q, "q")?.into(),
        v: vec3(v, "v")?.into(),
        q_d: vec3(q_d, "q_d")?.into(),
        dq_d: vec3(dq_d, "dq_d")?.into(),
        ddq_d: vec3(ddq_d, "ddq_d")?.into(),
    })
}

/// `step`'s arguments checked, in order: the five vectors, `dt`, then `out` (all before the
/// controller is touched, so a refusal changes nothing).
#[inline(always)]
fn step_args<'py>(
    a: [&Bound<'py, PyAny>; 5],
    dt: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Input<f64>, f64, Option<crate::convert::Out3<'py>>)> {
    let input = step_input(a)?;
    let dt = positive(crate::convert::arg::dt(dt)?, "dt")?;
    Ok((input, dt, out.filter(|o| !o.is_none()).map(crate::convert::out3).transpose()?))
}

/// The wrench as `out` (filled) or a new (3,) array.
#[inline]
fn give<'py>(py: Python<'py>, out: Option<crate::convert::Out3<'py>>, tau: &[f64; 3]) -> Bound<'py, PyAny> {
    match out {
        Some(out) => out.write(tau),
        None => PyArray1::from_slice(py, tau).into_any(),
    }
}

/// The (3,) arrays `Controller.step` returns its wrench in when no `out` is given.
///
/// A new numpy array and its deallocation cost about 70 ns, most of a call's budget
/// (BENCHMARKS.md, "Fastcall `Controller.step`"). An array that only this object references
/// (reference count 1: the caller has dropped what an earlier call returned) can be seen by
/// no one, so filling it again is indistinguishable from allocating a new one -- the trick
/// CPython's `zip` and `enumerate` play with their result tuples -- provided it is still a
/// writable (3,) float64 array (a caller may have changed its flags, shape or dtype in
/// place before dropping it; such an array is simply replaced). Two slots cover
/// `tau = ctrl.step(...)` in a loop, where the previous result is still bound while the
/// next call runs.
#[derive(Debug, Default)]
struct Results {
    slots: [Option<Py<PyArray1<f64>>>; 2],
    /// The slot a new array goes into when neither is free.
    next: usize,
}

impl Results {
    #[inline(always)]
    fn give<'py>(&mut self, py: Python<'py>, tau: &[f64; 3]) -> Bound<'py, PyAny> {
        for a in self.slots.iter().flatten() {
            // SAFETY: a live object (the slot holds a reference), GIL held.
            if unsafe { pyo3::ffi::Py_REFCNT(a.as_ptr()) } == 1
                && let Ok(out) = crate::convert::out3(a.bind(py).as_any())
            {
                return out.write(tau);
            }
        }
        let a = PyArray1::from_slice(py, tau);
        // The array this replaces is released through `Bound` (a direct decref): `step`
        // runs in the fastcall trampoline, where pyo3 does not count the thread as attached
        // and would queue a dropped `Py` for later instead.
        if let Some(old) = self.slots.get_mut(self.next).and_then(|s| s.replace(a.clone().unbind())) {
            drop(old.into_bound(py));
        }
        self.next = (self.next + 1) % self.slots.len();
        a.into_any()
    }
}

/// `Controller.step`'s docstring; its first line is the text signature `inspect.signature`
/// and stubtest read (the method is made by [`fastcall::install`], not by pyo3).
pub(crate) const STEP_DOC: &str = "step($self, q, v, q_d, dq_d, ddq_d, dt, out=None)\n--\n\n\
One control step over `dt` seconds (control-law.md): measured pose `q` (world) and body
velocity `v`, reference `q_d`, `dq_d`, `ddq_d` (world). Returns the body wrench
`[Fx, Fy, Mz]` as a (3,) float64 array: one no one else holds (an array an earlier
call returned and every holder has since dropped may be filled again), or `out` (a
writable (3,) float64 array, positional or keyword) filled and returned. Every parameter may be given by keyword. A wrong shape, a non-finite value or
`dt <= 0` raises `ValueError` naming the argument and changes nothing (`out` included).";

impl Controller {
    /// `step`'s work once the arguments are bound (shared by the fastcall method and the
    /// pyo3-generated benchmark twin `_step_pyo3`): the arguments are converted first (their
    /// `__float__` / `__array__` may use this controller), then the controller is borrowed
    /// ([`crate::busy`]) for the step alone.
    #[inline(always)]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        vectors: [&Bound<'py, PyAny>; 5],
        dt: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (input, dt, out) = step_args(vectors, dt, out)?;
        let mut c = crate::busy::write(slf)?;
        let tau = c.checked_step(&input, dt)?;
        Ok(match out {
            Some(out) => out.write(&tau),
            None => c.results.give(slf.py(), &tau),
        })
    }

    /// One step of the core on checked inputs; a step the core refuses (overflow) raises
    /// `ValueError` and leaves the state as it was.
    #[inline(always)]
    fn checked_step(&mut self, input: &Input<f64>, dt: f64) -> PyResult<[f64; 3]> {
        let o = self.core.step(input, dt);
        if o.faults.is_rejected() {
            // Inputs were checked before: only finite values so large that an intermediate
            // would overflow get here. Name the argument holding the largest of them.
            let args =
                [("q", &input.q), ("v", &input.v), ("q_d", &input.q_d), ("dq_d", &input.dq_d), ("ddq_d", &input.ddq_d)];
            let big = |v: &Vector3<f64>| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let (name, _) =
                args.iter().fold(("q", -1.0), |(n, m), (a, v)| if big(v) > m { (a, big(v)) } else { (n, m) });
            return Err(value_error(
                name,
                format!("values so large that the step would overflow ({:?}); refused, state unchanged", o.faults),
            ));
        }
        self.last = o;
        Ok(o.tau)
    }
}

/// `Controller.step`'s parameters.
static STEP_SIGNATURE: Signature = Signature {
    qualname: "Controller.step",
    params: &["q", "v", "q_d", "dq_d", "ddq_d", "dt", "out"],
    required: 6,
    interned: PyOnceLock::new(),
};

/// `step`'s arguments: the five vectors, `dt`, `out`.
type StepParams<'a, 'py> = ([&'a Bound<'py, PyAny>; 5], &'a Bound<'py, PyAny>, Option<&'a Bound<'py, PyAny>>);

/// The arguments of a `step`-shaped call, bound by [`STEP_SIGNATURE`].
fn step_params<'a, 'py>(a: &'a fastcall::Args<'_, 'py>) -> PyResult<StepParams<'a, 'py>> {
    match a {
        [Some(q), Some(v), Some(q_d), Some(dq_d), Some(ddq_d), Some(dt), out, ..] => {
            Ok(([q, v, q_d, dq_d, ddq_d], dt, out.as_deref()))
        }
        // `Signature::bind` has refused a call missing any of them.
        _ => Err(pyo3::exceptions::PyTypeError::new_err("Controller.step(): missing arguments")),
    }
}

/// `Controller.step` with the fastcall convention (see [`fastcall`]).
pub(crate) struct Step;

impl FastMethod for Step {
    fn signature() -> &'static Signature {
        &STEP_SIGNATURE
    }
    fn call<'py>(slf: &Bound<'py, PyAny>, a: &fastcall::Args<'_, 'py>) -> PyResult<Bound<'py, PyAny>> {
        let (vectors, dt, out) = step_params(a)?;
        Controller::step(slf.cast::<Controller>()?, vectors, dt, out)
    }
}

/// Benchmark helpers, not API: `step` through the fastcall path cut short after stage
/// `STAGE`; each stage adds to the one before: 0 `_noop_fast` (arguments bound, controller
/// borrowed, returns `None`), 1 `_read_fast` (+ the five vectors read and checked), 2
/// `_read_dt_fast` (+ `dt` and `out` checked, zeros written to `out` and `out` returned as
/// `step` returns it); `step` itself adds the control step. The differences decompose the
/// cost of a call (benchmarks/step_overhead.py).
pub(crate) struct Partial<const STAGE: u8>;

impl<const STAGE: u8> FastMethod for Partial<STAGE> {
    fn signature() -> &'static Signature {
        &STEP_SIGNATURE
    }
    fn call<'py>(slf: &Bound<'py, PyAny>, a: &fastcall::Args<'_, 'py>) -> PyResult<Bound<'py, PyAny>> {
        let (vectors, dt, out) = step_params(a)?;
        let _c = crate::busy::write(slf.cast::<Controller>()?)?;
        let py = slf.py();
        Ok(match STAGE {
            0 => py.None().into_bound(py),
            1 => {
                std::hint::black_box(&step_input(vectors)?);
                py.None().into_bound(py)
            }
            _ => {
                let (input, dt, out) = step_args(vectors, dt, out)?;
                std::hint::black_box((&input, dt));
                give(py, out, &[0.0; 3])
            }
        })
    }
}

/// The benchmark-only fastcall methods of `Controller` (name, implementation), installed
/// with `step`'s text signature.
pub(crate) fn install_bench_methods(class: &Bound<'_, PyType>) -> PyResult<()> {
    type Install = fn(&Bound<'_, PyType>, &'static str, &str) -> PyResult<()>;
    let methods: [(&'static str, Install); 4] = [
        ("_noop_fast", fastcall::install::<Partial<0>>),
        ("_read_fast", fastcall::install::<Partial<1>>),
        ("_read_dt_fast", fastcall::install::<Partial<2>>),
        ("_timed_step", fastcall::install::<TimedStep>),
    ];
    for (name, install) in methods {
        install(
            class,
            name,
            &format!("{name}($self, q, v, q_d, dq_d, ddq_d, dt, out=None)\n--\n\nBenchmark helper, not API."),
        )?;
    }
    Ok(())
}

/// Benchmark helper, not API (`Controller._timed_step`): `step` through the fastcall path
/// with the core's step alone timed (`Instant` around it), the nanoseconds added to a
/// counter `_bench_timer()` returns; compared with `_bench_step_each` (the same timing in
/// a Rust loop) it shows whether the step itself runs slower between Python bytecodes.
pub(crate) struct TimedStep;

static TIMED_NS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl FastMethod for TimedStep {
    fn signature() -> &'static Signature {
        &STEP_SIGNATURE
    }
    fn call<'py>(slf: &Bound<'py, PyAny>, a: &fastcall::Args<'_, 'py>) -> PyResult<Bound<'py, PyAny>> {
        let (vectors, dt, out) = step_params(a)?;
        let (input, dt, out) = step_args(vectors, dt, out)?;
        let mut c = crate::busy::write(slf.cast::<Controller>()?)?;
        let start = std::time::Instant::now();
        let tau = c.checked_step(&input, dt)?;
        TIMED_NS.fetch_add(start.elapsed().as_nanos() as u64, std::sync::atomic::Ordering::Relaxed);
        Ok(give(slf.py(), out, &tau))
    }
}

/// Benchmark helper, not API: the nanoseconds `Controller._timed_step` has counted since the
/// last call (and resets the counter).
#[pyfunction]
pub(crate) fn _bench_timer() -> u64 {
    TIMED_NS.swap(0, std::sync::atomic::Ordering::Relaxed)
}

/// Benchmark helper, not API: like `_bench_step`, but each step timed alone as
/// `Controller._timed_step` times it; returns the sum in nanoseconds.
#[pyfunction]
pub(crate) fn _bench_step_each(
    ctrl: &Bound<'_, Controller>,
    q: &Bound<'_, PyAny>,
    v: &Bound<'_, PyAny>,
    q_d: &Bound<'_, PyAny>,
    dq_d: &Bound<'_, PyAny>,
    ddq_d: &Bound<'_, PyAny>,
    dt: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = crate::convert::arg::n)] n: usize,
) -> PyResult<u64> {
    let n = bench_count(n)?;
    let (input, dt, _) = step_args([q, v, q_d, dq_d, ddq_d], dt, None)?;
    let mut c = crate::busy::write(ctrl)?;
    let mut total = 0u64;
    for _ in 0..n {
        let start = std::time::Instant::now();
        std::hint::black_box(c.checked_step(std::hint::black_box(&input), dt)?);
        total += start.elapsed().as_nanos() as u64;
    }
    Ok(total)
}

/// The step count of the benchmark helpers, which hold the GIL (Ctrl-C waits for them):
/// at most [`MAX_ITERATIONS`] (about a second of steps), else `ValueError` naming `n`.
fn bench_count(n: usize) -> PyResult<usize> {
    if n > MAX_ITERATIONS {
        return Err(value_error("n", format!("{n} is above the limit of {MAX_ITERATIONS}")));
    }
    Ok(n)
}

/// K of a controller (borrowed for reading, [`crate::busy`]).
fn slf_neurons(slf: &Bound<'_, Controller>) -> PyResult<usize> {
    Ok(crate::busy::read(slf)?.neurons)
}

fn frobenius(w: &[f64]) -> f64 {
    w.iter().map(|x| x * x).sum::<f64>().sqrt()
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

    /// Benchmark helper, not API: a method that takes whatever it is given and does nothing,
    /// called like `step` (six arguments, `out=`): the floor of a pyo3-generated call with
    /// this build (abi3-py39: the arguments arrive as a tuple and a dict) and the `&mut self`
    /// borrow.
    #[pyo3(signature = (*_args, **_kwargs))]
    fn _noop(slf: &Bound<'_, Self>, _args: &Bound<'_, PyTuple>, _kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
        crate::busy::write(slf).map(drop)
    }

    /// Benchmark helper, not API: `step`'s signature generated by pyo3 (a tuple per call),
    /// doing nothing: the floor of the pyo3-generated method, beside `_noop_fast` (the
    /// fastcall one, [`Partial`]) in benchmarks/step_overhead.py.
    #[pyo3(signature = (q, v, q_d, dq_d, ddq_d, dt, out=None))]
    fn _noop_sig(
        slf: &Bound<'_, Self>,
        q: &Bound<'_, PyAny>,
        v: &Bound<'_, PyAny>,
        q_d: &Bound<'_, PyAny>,
        dq_d: &Bound<'_, PyAny>,
        ddq_d: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
        out: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let _ = (q, v, q_d, dq_d, ddq_d, dt, out);
        crate::busy::write(slf).map(drop)
    }

    /// Benchmark helper, not API: the whole `step` through a pyo3-generated method (what
    /// `step` was before the fastcall path), for an interleaved before/after comparison.
    #[pyo3(signature = (q, v, q_d, dq_d, ddq_d, dt, out=None))]
    fn _step_pyo3<'py>(
        slf: &Bound<'py, Self>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        q_d: &Bound<'py, PyAny>,
        dq_d: &Bound<'py, PyAny>,
        ddq_d: &Bound<'py, PyAny>,
        dt: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        Self::step(slf, [q, v, q_d, dq_d, ddq_d], dt, out)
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

    /// Centres, (K, 12) float64, in scaled input units. Assigning checks shape and
    /// finiteness (`ValueError`, state unchanged).
    #[getter]
    fn get_centers<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        matrix(slf.py(), crate::busy::read(slf)?.core.centres(), INPUTS)
    }

    #[setter]
    fn set_centers(slf: &Bound<'_, Self>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let k = slf_neurons(slf)?;
        let d = finite_array(value, "centers", &[k, INPUTS])?;
        crate::busy::write(slf)?.core.set_centres(&d).map_err(|e| value_error("centers", e))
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
    /// initial centres for a controller built with `Controller(...)`), clocks restart.
    fn reset(slf: &Bound<'_, Self>) -> PyResult<()> {
        let mut c = crate::busy::write(slf)?;
        c.core.reset();
        c.last = Out { w_norm: frobenius(&c.core.weights()), awake: c.core.awake(), ..Out::default() };
        Ok(())
    }

    /// The whole controller (configuration and adapted state, omr-core's persistence
    /// format inside, CRC-checked) as bytes; `Controller.from_bytes` rebuilds it.
    fn to_bytes<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyBytes>> {
        let c = crate::busy::read(slf)?;
        let b = blob::encode(c.core.dtype(), c.core.neurons(), &c.core.config(), &c.core.save());
        Ok(PyBytes::new(slf.py(), &b))
    }

    /// Rebuilds a controller from `to_bytes()`; corrupted or foreign data raises
    /// `ValueError` naming `data`.
    #[staticmethod]
    fn from_bytes(#[pyo3(from_py_with = crate::convert::arg::data)] data: Vec<u8>) -> PyResult<Self> {
        let p = blob::decode(&data).map_err(|e| value_error("data", e))?;
        let core = new_controller(p.dtype, p.neurons, &p.config)
            .ok_or_else(|| value_error("data", format!("unsupported neuron count {}", p.neurons)))?
            .map_err(|e| value_error("data", format!("stored configuration refused: {e}")))?;
        let mut c = Self::from_core(core);
        c.core.load(p.state).map_err(|e| value_error("data", format!("stored state refused: {e:?}")))?;
        c.last.w_norm = frobenius(&c.core.weights());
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

fn parse_config(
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

/// An RBF network fitted offline by `omr.fit` (the paper's RBF-NN-A), with the fit's report.
/// Build a controller around it with `Controller.from_network(network, ...)`.
#[pyclass(module = "omr._omr", frozen)]
#[derive(Debug)]
pub(crate) struct Network {
    net: Box<dyn AnyNetwork>,
    input_scale: Vec<f64>,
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
    /// Centres, (K, 12) float64, scaled input units.
    #[getter]
    fn centers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        matrix(py, self.net.centres(), INPUTS)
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
/// network inputs `[dv_r, v_r, v, q]` per sample, `tau` (N, 3) the wrenches. Centres:
/// `centres="random"` (uniform in `[-centre_range, centre_range]`, the paper) or
/// `"kmeans"` (k-means++ and `kmeans_iterations` Lloyd steps); widths: `width` for all
/// (the paper: 1), or `width_factor` times the distance to the nearest other centre; then
/// ridge least squares and gradient refinement (`learning_rate`, `max_epochs`,
/// `target_error`: the paper's 0.3, 300, 0.01). `kmeans_iterations` and `max_epochs` are
/// at most 1 000 000. Runs without the GIL; Ctrl-C (on the main thread) stops it between
/// iterations with `KeyboardInterrupt`. Huge or tiny targets are scaled internally; data
/// so large that the network would overflow raises `ValueError` naming `X` or `tau`.
#[pyfunction]
#[pyo3(signature = (X, tau, *, neurons=25, dtype="float64".to_string(), centres="random".to_string(), seed=0, centre_range=1.0, kmeans_iterations=10, width=1.0, width_factor=None, input_scale=None, ridge=1e-6, learning_rate=0.3, max_epochs=300, target_error=0.01), text_signature = "(X, tau, *, neurons=25, dtype='float64', centres='random', seed=0, centre_range=1.0, kmeans_iterations=10, width=1.0, width_factor=None, input_scale=None, ridge=1e-06, learning_rate=0.3, max_epochs=300, target_error=0.01)")]
#[allow(non_snake_case)]
pub(crate) fn fit(
    py: Python<'_>,
    X: &Bound<'_, PyAny>,
    tau: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = crate::convert::arg::neurons)] neurons: usize,
    #[pyo3(from_py_with = crate::convert::arg::dtype)] dtype: String,
    #[pyo3(from_py_with = crate::convert::arg::centres)] centres: String,
    #[pyo3(from_py_with = crate::convert::arg::seed)] seed: u64,
    #[pyo3(from_py_with = crate::convert::arg::centre_range)] centre_range: f64,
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
    let centres = match &*centres {
        "random" => CentreInit::Random { seed, range: centre_range },
        "kmeans" => CentreInit::KMeansPlusPlus { seed, iterations: kmeans_iterations },
        other => return Err(value_error("centres", format!("{other:?}: use \"random\" or \"kmeans\""))),
    };
    let widths = match width_factor {
        Some(factor) => WidthInit::NearestCentre { factor },
        None => WidthInit::Fixed(width),
    };
    let opts = FitOptions {
        centres,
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
                "centres" => "centre_range",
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
                "centre_range" | "learning_rate" | "target_error" => "must be finite and >= 0",
                "input_scale" => "every entry must be finite and >= 0",
                _ => "out of range",
            };
            let value = match arg {
                "ridge" => format!(", got {ridge}"),
                "width_factor" => format!(", got {}", width_factor.unwrap_or(f64::NAN)),
                "width" => format!(", got {width}"),
                "centre_range" => format!(", got {centre_range}"),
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

/// Benchmark helper, not API: `n` steps of `ctrl`'s Rust controller on one input with no
/// Python in the loop (the same trait call `Controller.step` makes); returns the seconds.
#[pyfunction]
pub(crate) fn _bench_step(
    ctrl: &Bound<'_, Controller>,
    q: &Bound<'_, PyAny>,
    v: &Bound<'_, PyAny>,
    q_d: &Bound<'_, PyAny>,
    dq_d: &Bound<'_, PyAny>,
    ddq_d: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = crate::convert::arg::dt)] dt: f64,
    #[pyo3(from_py_with = crate::convert::arg::n)] n: usize,
) -> PyResult<f64> {
    let n = bench_count(n)?;
    let input = step_input([q, v, q_d, dq_d, ddq_d])?;
    positive(dt, "dt")?;
    let mut c = crate::busy::write(ctrl)?;
    let start = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(c.core.step(std::hint::black_box(&input), dt));
    }
    Ok(start.elapsed().as_secs_f64())
}
