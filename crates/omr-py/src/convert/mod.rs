//! Python values in and out, one rule for every entry point: numbers, vectors and matrices
//! checked for kind, shape and finiteness with the argument named (here), the scalar
//! arguments by name ([`arg`]), and Python data <-> TOML values ([`data`]).

pub(crate) mod arg;
pub(crate) mod data;

use numpy::{
    AllowTypeChange, PyArray1, PyArrayDescr, PyArrayDescrMethods, PyArrayLikeDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods, npyffi,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyByteArray, PyBytes, PyComplex, PyFloat, PyInt, PyString, PyTuple};

/// A `ValueError` whose message starts with the argument's name.
pub(crate) fn value_error(arg: &str, msg: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{arg}: {msg}"))
}

/// A `TypeError` whose message starts with the argument's name.
pub(crate) fn type_error(arg: &str, msg: impl std::fmt::Display) -> PyErr {
    PyTypeError::new_err(format!("{arg}: {msg}"))
}

/// numpy dtype kinds taken as numbers: signed and unsigned integers and floats. Everything
/// else (bool, complex, datetime64, timedelta64, str, bytes, object, structured) is refused
/// with a `TypeError` naming the argument rather than reinterpreted.
const REAL_KINDS: &[u8] = b"iuf";

/// What a numpy dtype kind is, for the error message.
pub(crate) fn kind_name(kind: u8) -> &'static str {
    match kind {
        b'b' => "bool",
        b'c' => "complex",
        b'M' => "datetime64",
        b'm' => "timedelta64",
        b'U' => "str",
        b'S' => "bytes",
        b'O' => "object",
        b'V' => "structured (void)",
        _ => "non-numeric",
    }
}

/// `numpy.asarray` and `numpy.generic`, fetched once per process.
fn numpy_objects(py: Python<'_>) -> PyResult<&(Py<PyAny>, Py<PyAny>)> {
    static NP: PyOnceLock<(Py<PyAny>, Py<PyAny>)> = PyOnceLock::new();
    NP.get_or_try_init(py, || {
        let np = py.import("numpy")?;
        Ok((np.getattr("asarray")?.unbind(), np.getattr("generic")?.unbind()))
    })
}

/// A `numpy.ma` masked array with a masked entry, refused (`ValueError` naming `arg`): its
/// data holds something at a masked place, and reading it would use a value the user
/// marked as missing. A masked array with nothing masked is taken like its data.
#[inline]
fn refuse_masked(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<()> {
    // Neither a plain ndarray (the common case, one pointer compare) nor a non-array can be
    // a masked array.
    let py = obj.py();
    // SAFETY: `obj` is a live object (borrowed), the GIL is held; only its type is read.
    let ty = unsafe { pyo3::ffi::Py_TYPE(obj.as_ptr()) };
    if ty == Numpy::get(py).ndarray || !obj.is_instance_of::<PyUntypedArray>() {
        return Ok(());
    }
    refuse_masked_slow(obj, arg)
}

#[cold]
fn refuse_masked_slow(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<()> {
    static MA: PyOnceLock<(Py<PyAny>, Py<PyAny>)> = PyOnceLock::new();
    let py = obj.py();
    let (masked_array, is_masked) = MA.get_or_try_init(py, || -> PyResult<_> {
        let ma = py.import("numpy.ma")?;
        Ok((ma.getattr("MaskedArray")?.unbind(), ma.getattr("is_masked")?.unbind()))
    })?;
    if obj.is_instance(masked_array.bind(py))? && is_masked.bind(py).call1((obj,))?.is_truthy()? {
        return Err(value_error(
            arg,
            "a masked array with masked entries; fill them first (a.filled(value)) or pass a plain array",
        ));
    }
    Ok(())
}

/// Strings, bytes and bools: values numpy or Python would turn into numbers, refused.
fn not_a_number(obj: &Bound<'_, PyAny>) -> bool {
    obj.is_instance_of::<PyString>()
        || obj.is_instance_of::<PyBytes>()
        || obj.is_instance_of::<PyByteArray>()
        || obj.is_instance_of::<PyBool>()
        || obj.is_none()
}

/// An array of real numbers as numpy sees it: `obj` itself if it is an ndarray, else
/// `numpy.asarray(obj)` (which calls `__array__` and reads sequences); its dtype must be an
/// integer or floating one ([`REAL_KINDS`]), else `TypeError` naming `arg`.
fn real_ndarray<'py>(obj: &Bound<'py, PyAny>, arg: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    let py = obj.py();
    if not_a_number(obj) {
        return Err(type_error(arg, format!("expected an array of real numbers, got {}", type_name(obj))));
    }
    let a = match obj.cast::<PyUntypedArray>() {
        Ok(a) => {
            refuse_masked(obj, arg)?;
            a.clone()
        }
        Err(_) => {
            let (asarray, _) = numpy_objects(py)?;
            let a = asarray.bind(py).call1((obj,)).map_err(|e| {
                if e.is_instance_of::<PyValueError>(py) || e.is_instance_of::<PyTypeError>(py) {
                    type_error(arg, format!("expected an array of real numbers, got {} ({e})", type_name(obj)))
                } else {
                    e // raised by the user's own code (`__array__`, `__len__`, ...): theirs to see
                }
            })?;
            a.cast_into::<PyUntypedArray>()
                .map_err(|_| type_error(arg, format!("expected an array of real numbers, got {}", type_name(obj))))?
        }
    };
    let kind = a.dtype().kind();
    if !REAL_KINDS.contains(&kind) {
        let what = if obj.is_instance_of::<PyUntypedArray>() { "an array" } else { "a sequence" };
        return Err(type_error(
            arg,
            format!(
                "expected real numbers (an integer or floating dtype), got {what} of {} ({}); convert it explicitly",
                kind_name(kind),
                a.dtype()
            ),
        ));
    }
    Ok(a)
}

/// A float64 array-like of any shape, flattened in C order, with its shape. Accepted: numpy
/// arrays of an integer or floating dtype, and anything `numpy.asarray` turns into one
/// (lists, tuples, objects with `__array__`); refused with `TypeError` naming `arg`: bool,
/// complex, datetime64, timedelta64, str, bytes and object data (see [`REAL_KINDS`]).
pub(crate) fn array(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    array_of(obj, arg, None)
}

/// [`array`], refused before anything is copied when its shape is not `want` (`ValueError`
/// naming `arg`). The copy is allocated fallibly: an array too large for memory (a
/// broadcast view of 10^12 entries costs numpy nothing) raises `MemoryError` naming `arg`
/// instead of aborting the process.
fn array_of(obj: &Bound<'_, PyAny>, arg: &str, want: Option<&[usize]>) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let a = real_ndarray(obj, arg)?;
    if let Some(want) = want
        && a.shape() != want
    {
        return Err(value_error(arg, format!("expected shape {}, got {}", fmt_shape(want), fmt_shape(a.shape()))));
    }
    let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> = a.extract().map_err(|e: PyErr| {
        if e.is_instance_of::<pyo3::exceptions::PyMemoryError>(obj.py()) {
            // numpy's conversion to float64 did not fit in memory.
            pyo3::exceptions::PyMemoryError::new_err(format!("{arg}: the conversion to float64 does not fit in memory"))
        } else {
            type_error(arg, format!("expected an array of real numbers, got {} ({e})", type_name(obj)))
        }
    })?;
    let shape = a.shape().to_vec();
    let mut data = Vec::new();
    data.try_reserve_exact(a.len()).map_err(|_| {
        pyo3::exceptions::PyMemoryError::new_err(format!(
            "{arg}: {} entries (shape {}) do not fit in memory",
            a.len(),
            fmt_shape(&shape)
        ))
    })?;
    data.extend(a.as_array().iter().copied());
    Ok((data, shape))
}

/// A real number: an `int` or `float` (not a `bool`), a numpy integer or floating scalar (or
/// 0-d array), or another object implementing `__float__` / `__index__` (a `Fraction`, a
/// `Decimal`) other than a str, bytes or complex. Refused with `TypeError` naming `arg`;
/// an int beyond the float range is a `ValueError`. An exception the object's own
/// `__float__` raises (other than a `TypeError`) propagates as it is.
#[inline]
pub(crate) fn real(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<f64> {
    if let Ok(f) = obj.cast_exact::<PyFloat>() {
        return Ok(f.value());
    }
    real_slow(obj, arg)
}

#[cold]
fn real_slow(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<f64> {
    let py = obj.py();
    if not_a_number(obj) {
        return Err(type_error(arg, format!("expected a real number (int or float), got {}", type_name(obj))));
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Ok(f.value());
    }
    if obj.is_instance_of::<PyInt>() {
        return obj.extract::<f64>().map_err(|_| value_error(arg, "integer out of the float range"));
    }
    let (_, generic) = numpy_objects(py)?;
    if obj.is_instance(generic.bind(py))? || obj.is_instance_of::<PyUntypedArray>() {
        let a = real_ndarray(obj, arg)?;
        if a.ndim() != 0 {
            return Err(type_error(
                arg,
                format!("expected a real number, got an array of shape {}", fmt_shape(a.shape())),
            ));
        }
        return obj.extract::<f64>().map_err(|e| type_error(arg, e));
    }
    if obj.is_instance_of::<PyComplex>() {
        return Err(type_error(arg, "expected a real number, got complex"));
    }
    if obj.hasattr("__float__")? || obj.hasattr("__index__")? {
        return obj
            .extract::<f64>()
            .map_err(|e| if e.is_instance_of::<PyTypeError>(py) { type_error(arg, e) } else { e });
    }
    Err(type_error(arg, format!("expected a real number (int or float), got {}", type_name(obj))))
}

/// A whole number for a count or a seed: an `int` or a numpy integer (not a `bool`, not a
/// float), in `T`'s range (`ValueError` naming `arg` otherwise).
pub(crate) fn whole<T: for<'a, 'py> FromPyObject<'a, 'py>>(
    obj: &Bound<'_, PyAny>,
    arg: &str,
    range: &str,
) -> PyResult<T> {
    let py = obj.py();
    if not_a_number(obj) || obj.is_instance_of::<PyFloat>() {
        return Err(type_error(arg, format!("expected {range} int, got {}", type_name(obj))));
    }
    if !obj.is_instance_of::<PyInt>() {
        let (_, generic) = numpy_objects(py)?;
        if obj.is_instance(generic.bind(py))? {
            let kind = obj.getattr("dtype")?.cast_into::<PyArrayDescr>().map(|d| d.kind()).unwrap_or(b'O');
            if !b"iu".contains(&kind) {
                return Err(type_error(arg, format!("expected {range} int, got a numpy {}", kind_name(kind))));
            }
        }
    }
    obj.extract::<T>().map_err(|e| {
        let e: PyErr = e.into();
        if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(py) {
            value_error(arg, format!("expected {range} int, got {obj} (out of range)"))
        } else if e.is_instance_of::<PyTypeError>(py) {
            type_error(arg, format!("expected {range} int, got {}", type_name(obj)))
        } else {
            e
        }
    })
}

/// A float64 array of exactly `shape`, every entry finite.
pub(crate) fn finite_array(obj: &Bound<'_, PyAny>, arg: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    let (data, _) = array_of(obj, arg, Some(shape))?;
    check_finite(&data, arg, shape)?;
    Ok(data)
}

/// Refuses the first non-finite entry, naming its index.
pub(crate) fn check_finite(data: &[f64], arg: &str, shape: &[usize]) -> PyResult<()> {
    if let Some((i, x)) = data.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        let at = match shape {
            [_, cols] if *cols > 0 => format!("[{}, {}]", i / cols, i % cols),
            _ => format!("[{i}]"),
        };
        return Err(value_error(arg, format!("entry {at} is {x} (must be finite)")));
    }
    Ok(())
}

/// numpy's ndarray type and its own float64 descriptor (native byte order), fetched once
/// per process: an array whose descriptor is this very object holds native f64, which
/// [`f64x3`] then reads without asking numpy anything else.
#[derive(Clone, Copy)]
struct Numpy {
    ndarray: *mut pyo3::ffi::PyTypeObject,
    f64: *mut npyffi::PyArray_Descr,
}

impl Numpy {
    #[inline]
    fn get(py: Python<'_>) -> Self {
        static CACHE: PyOnceLock<(Py<PyAny>, Py<PyArrayDescr>)> = PyOnceLock::new();
        let (ndarray, f64) = CACHE.get_or_init(py, || {
            // SAFETY: numpy's API table holds its (immortal) type objects; GIL held.
            let t = unsafe { npyffi::get_type_object(py, npyffi::NpyTypes::PyArray_Type) };
            let t = unsafe { Bound::from_borrowed_ptr(py, t.cast()) };
            (t.unbind(), PyArrayDescr::of::<f64>(py).unbind())
        });
        Self { ndarray: ndarray.as_ptr().cast(), f64: f64.as_ptr().cast() }
    }

    /// The fields of `obj` if it is a numpy array (numpy's own type, not a subclass) of
    /// shape (3,) whose descriptor is numpy's own float64 one, else `None`.
    #[inline]
    fn exact_f64x3<'a>(self, obj: &'a Bound<'_, PyAny>) -> Option<&'a npyffi::PyArrayObject_fields> {
        // SAFETY: the type check makes `obj` a numpy array, whose object layout starts with
        // `PyArrayObject`; the GIL is held and `obj` is borrowed for the returned lifetime,
        // so the fields stay valid; `dimensions` has `nd` entries.
        unsafe {
            // numpy's own ndarray type exactly: subclasses (a masked array, whose mask the
            // data pointer knows nothing of) take the general path.
            if pyo3::ffi::Py_TYPE(obj.as_ptr()) != self.ndarray {
                return None;
            }
            let a = &(*obj.as_ptr().cast::<npyffi::PyArrayObject>()).fields;
            (a.nd == 1 && *a.dimensions == 3 && a.descr == self.f64).then_some(a)
        }
    }
}

/// The fields of `obj` if it is a numpy array of shape (3,) holding native float64, else
/// `None` (the general path then handles it, with the same results).
#[inline]
fn f64x3<'a>(obj: &'a Bound<'_, PyAny>) -> Option<&'a npyffi::PyArrayObject_fields> {
    let py = obj.py();
    let np = Numpy::get(py);
    if let Some(a) = np.exact_f64x3(obj) {
        return Some(a);
    }
    // SAFETY: as in `exact_f64x3`.
    unsafe {
        if npyffi::PyArray_Check(py, obj.as_ptr()) == 0 {
            return None;
        }
        let a = &(*obj.as_ptr().cast::<npyffi::PyArrayObject>()).fields;
        if a.nd != 1 || *a.dimensions != 3 {
            return None;
        }
        // A descriptor numpy calls equivalent to its own (native float64 all the same; a
        // big-endian one is not).
        (npyffi::PY_ARRAY_API.PyArray_EquivTypes(py, a.descr, np.f64) != 0).then_some(a)
    }
}

/// `N` 3-vectors at once if every one is a (3,) array with numpy's own float64 descriptor
/// and every entry is finite (the common call of `Controller.step`: one lookup of numpy's
/// pointers, one finiteness test for all); else `None`, and the caller takes [`vec3`] per
/// argument, which gives the same values or the error naming the argument.
#[inline]
pub(crate) fn vectors_fast<const N: usize>(objs: [&Bound<'_, PyAny>; N]) -> Option<[[f64; 3]; N]> {
    let Some(first) = objs.first() else {
        return Some([[0.0; 3]; N]);
    };
    let np = Numpy::get(first.py());
    let mut v = [[0.0; 3]; N];
    for (o, x) in objs.iter().zip(v.iter_mut()) {
        // SAFETY: from `exact_f64x3`, GIL held.
        *x = unsafe { read3(np.exact_f64x3(o)?) };
    }
    v.as_flattened().iter().all(|x| x.is_finite()).then_some(v)
}

/// The three entries of a (3,) float64 array (any stride).
///
/// SAFETY (caller): `a` comes from [`f64x3`] and the GIL is held.
unsafe fn read3(a: &npyffi::PyArrayObject_fields) -> [f64; 3] {
    // SAFETY: a (3,) array's entries are at `data + i * strides[0]`, i < 3, inside its
    // buffer; unaligned reads because numpy allows unaligned views.
    unsafe {
        let (p, s) = (a.data.cast::<u8>().cast_const(), *a.strides);
        core::array::from_fn(|i| p.offset(i as isize * s).cast::<f64>().read_unaligned())
    }
}

/// `out=`: a writable (3,) float64 array that receives the result (`TypeError` /
/// `ValueError` naming `out` otherwise; nothing is written then).
#[inline]
pub(crate) fn out3<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Out3<'py>> {
    let Some(a) = f64x3(obj) else {
        return Err(type_error("out", "expected a numpy array of shape (3,) and dtype float64 (native byte order)"));
    };
    if a.flags & npyffi::NPY_ARRAY_WRITEABLE == 0 {
        return Err(value_error("out", "the array is read-only"));
    }
    Ok(Out3 { obj: obj.clone(), data: a.data.cast(), stride: unsafe { *a.strides } })
}

/// A checked `out=` array (see [`out3`]).
pub(crate) struct Out3<'py> {
    obj: Bound<'py, PyAny>,
    data: *mut u8,
    stride: isize,
}

impl<'py> Out3<'py> {
    /// Writes `v` into the array and returns it.
    pub(crate) fn write(self, v: &[f64; 3]) -> Bound<'py, PyAny> {
        for (i, x) in v.iter().enumerate() {
            // SAFETY: checked by `out3` (a writable (3,) f64 array, kept alive by `obj`);
            // the GIL is held, so no one else touches it meanwhile.
            unsafe { self.data.offset(i as isize * self.stride).cast::<f64>().write_unaligned(*x) };
        }
        self.obj
    }
}

/// A 3-vector: a float64 numpy array read directly (the hot path of `Controller.step`),
/// else anything [`array`] takes. Every entry must be finite.
pub(crate) fn vec3(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<[f64; 3]> {
    refuse_masked(obj, arg)?;
    let v = if let Some(a) = f64x3(obj) {
        // SAFETY: from `f64x3`, GIL held.
        unsafe { read3(a) }
    } else if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        if a.len() != 3 {
            return Err(value_error(arg, format!("expected shape (3,), got {}", fmt_shape(a.shape()))));
        }
        // Read directly rather than through `try_readonly`, whose borrow tracking costs
        // more than the control step itself. SAFETY: the GIL is held and nothing runs
        // between this read and the copy, so no Rust or Python code can write the array
        // meanwhile; `get` bounds-checks and follows the array's strides.
        let g = |i: usize| unsafe { a.get([i]).copied() };
        match (g(0), g(1), g(2)) {
            (Some(x), Some(y), Some(z)) => [x, y, z],
            _ => return Err(value_error(arg, "could not read the array")),
        }
    } else if let Some(v) = plain_tuple3(obj) {
        v
    } else {
        let d = finite_array(obj, arg, &[3])?;
        <[f64; 3]>::try_from(d.as_slice()).map_err(|_| value_error(arg, "expected 3 entries"))?
    };
    check_finite(&v, arg, &[3])?;
    Ok(v)
}

/// A tuple of three Python floats or ints (not bools), read without numpy; `None` for
/// anything else, which then goes through [`array`] (and its dtype rules).
#[inline]
fn plain_tuple3(obj: &Bound<'_, PyAny>) -> Option<[f64; 3]> {
    let t = obj.cast::<PyTuple>().ok().filter(|t| t.len() == 3)?;
    let f = |i: usize| -> Option<f64> {
        let x = t.get_item(i).ok()?;
        if let Ok(f) = x.cast::<PyFloat>() {
            Some(f.value())
        } else if x.is_instance_of::<PyInt>() && !x.is_instance_of::<PyBool>() {
            x.extract::<f64>().ok()
        } else {
            None
        }
    };
    Some([f(0)?, f(1)?, f(2)?])
}

/// A positive, finite time step.
pub(crate) fn positive(x: f64, arg: &str) -> PyResult<f64> {
    if x.is_finite() && x > 0.0 { Ok(x) } else { Err(value_error(arg, format!("must be finite and > 0, got {x}"))) }
}

pub(crate) fn fmt_shape(s: &[usize]) -> String {
    match s {
        [n] => format!("({n},)"),
        _ => format!("({})", s.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

pub(crate) fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// A (N,) float64 array of `d`.
pub(crate) fn array1<'py>(py: Python<'py>, d: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, d)
}

/// A (N, cols) float64 array of the row-major `d`.
pub(crate) fn matrix<'py>(py: Python<'py>, d: Vec<f64>, cols: usize) -> PyResult<Bound<'py, PyAny>> {
    let rows = d.len() / cols;
    Ok(PyArray1::from_vec(py, d).reshape([rows, cols])?.into_any())
}
