//! Python data (dicts, lists, numpy values) <-> TOML values: scenarios, robots and metrics
//! go through omr-sim's serde types, so its field checks and messages apply unchanged.

use numpy::{PyArrayDescr, PyArrayDescrMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::convert::{kind_name, type_error, type_name, value_error};

/// Deepest nesting of dicts and lists [`to_toml`] takes. A scenario is at most about five
/// levels deep; the bound keeps a dict that contains itself (or a list nested a million
/// deep) from recursing until the stack overflows, which would kill the interpreter.
pub(crate) const MAX_DEPTH: usize = 32;

/// Most entries of a numpy array [`to_toml`] takes (a scenario's longest arrays have a few
/// dozen): `tolist()` of a larger one would make a Python object per entry, and a
/// broadcast view of 10^12 entries costs numpy nothing but would exhaust the memory.
pub(crate) const MAX_TOML_ENTRIES: usize = 1_000_000;

/// Python data (dict, list, tuple, numpy array, str, int, float, bool) to a TOML value.
/// `None` entries of a dict are left out (TOML has no null: the field takes its default).
/// Nesting deeper than [`MAX_DEPTH`] is refused (`ValueError` naming the path).
pub(crate) fn to_toml(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
    to_toml_at(obj, path, 0)
}

fn to_toml_at(obj: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<toml::Value> {
    let nested = |path: &str| -> PyResult<usize> {
        if depth >= MAX_DEPTH {
            return Err(value_error(
                if path.is_empty() { "value" } else { path },
                format!("nested more than {MAX_DEPTH} levels deep (a dict or list that contains itself?)"),
            ));
        }
        Ok(depth + 1)
    };
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        let i: i64 = obj.extract().map_err(|_| value_error(path, "integer out of the 64-bit range"))?;
        return Ok(toml::Value::Integer(i));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| type_error(path, "dict keys must be strings"))?;
            if v.is_none() {
                continue;
            }
            let sub = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
            t.insert(key, to_toml_at(&v, &sub, nested(&sub)?)?);
        }
        return Ok(toml::Value::Table(t));
    }
    // numpy arrays and scalars: through `tolist()` (nested lists of Python numbers), for
    // the dtypes TOML has values for (bool, integer, floating, str); the others (complex,
    // datetime64, timedelta64 -- whose `tolist` may give plain ints --, bytes, object) are
    // refused rather than reinterpreted.
    if let Ok(dtype) = obj.getattr("dtype").and_then(|d| d.cast_into::<PyArrayDescr>().map_err(PyErr::from))
        && obj.hasattr("tolist")?
    {
        let kind = dtype.kind();
        let size: usize = obj.getattr("size")?.extract().unwrap_or(usize::MAX);
        if size > MAX_TOML_ENTRIES {
            return Err(value_error(
                if path.is_empty() { "value" } else { path },
                format!("a numpy array of {size} entries; at most {MAX_TOML_ENTRIES} are taken here"),
            ));
        }
        if !b"biufU".contains(&kind) {
            return Err(type_error(
                if path.is_empty() { "value" } else { path },
                format!("cannot be given as a numpy {} value ({dtype}); use numbers", kind_name(kind)),
            ));
        }
        return to_toml_at(&obj.call_method0("tolist")?, path, nested(path)?);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            let sub = format!("{path}[{i}]");
            a.push(to_toml_at(&v?, &sub, nested(&sub)?)?);
        }
        return Ok(toml::Value::Array(a));
    }
    Err(type_error(if path.is_empty() { "value" } else { path }, format!("cannot be given as {}", type_name(obj))))
}

/// A TOML value to Python data (tables become dicts).
pub(crate) fn from_toml<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(from_toml(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, from_toml(py, x)?)?;
            }
            d.into_any()
        }
    })
}
