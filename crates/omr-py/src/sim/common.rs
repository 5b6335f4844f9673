//! What the simulator's classes share: omr-sim's errors as Python exceptions naming the
//! field, TOML values of serde types, and (3,) arrays.

use numpy::PyArray1;
use omr_core::nalgebra::Vector3;
use omr_sim::{ScenarioError, SimError};
use pyo3::prelude::*;

use crate::convert::value_error;
use crate::error::OmrError;

pub(crate) fn toml_of<T: serde::Serialize>(x: &T) -> PyResult<toml::Value> {
    toml::Value::try_from(x).map_err(|e| OmrError::new_err(format!("serialization failed: {e}")))
}

/// A simulator error: `ValueError` naming the field for bad values, `OmrError` otherwise.
pub(crate) fn sim_error(e: SimError) -> PyErr {
    match &e {
        SimError::InvalidParameter { field, .. } => value_error(field, &e),
        SimError::NonFinite { what, .. } | SimError::OutOfRange { what, .. } => value_error(what, &e),
        _ => OmrError::new_err(e.to_string()),
    }
}

pub(crate) fn scenario_error(arg: &str, e: ScenarioError) -> PyErr {
    match e {
        ScenarioError::Sim(SimError::Diverged { .. }) => OmrError::new_err(e.to_string()),
        ScenarioError::UnknownController(_) => value_error("controller", e),
        _ => value_error(arg, e),
    }
}

/// A refusal of a scenario given as a dict: named by the field's path in the dict
/// (`duration`, `reference.radius`), not by a line of the TOML text made from it, which the
/// user never saw; a value of the wrong kind (serde's `invalid type: ...`) is a `TypeError`.
pub(crate) fn dict_error(arg: &str, e: ScenarioError) -> PyErr {
    match e {
        ScenarioError::Parse { field, message, .. } if !field.is_empty() => {
            if message.starts_with("invalid type:") {
                crate::convert::type_error(&field, message)
            } else {
                value_error(&field, message)
            }
        }
        ScenarioError::Invalid { field, reason, .. } => value_error(&field, reason),
        ScenarioError::Parse { message, .. } => {
            // A missing or unknown top-level key is named by itself (`duration: missing
            // field ...`, `colour: unknown field ...`).
            match message.strip_prefix("missing field `").and_then(|m| m.split('`').next()) {
                Some(key) => value_error(key, format!("{message} (required)")),
                None => match unknown_key(&message) {
                    Some(key) => value_error(key, &message),
                    None => value_error(arg, message),
                },
            }
        }
        e => scenario_error(arg, e),
    }
}

/// `colour` of serde's "unknown field `colour`, expected ..." refusal.
pub(crate) fn unknown_key(msg: &str) -> Option<&str> {
    msg.strip_prefix("unknown field `")?.split('`').next()
}

/// Two 3-vectors (`Simulator.measurement`'s `(q, v)`).
pub(crate) type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

pub(crate) fn arr3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}
