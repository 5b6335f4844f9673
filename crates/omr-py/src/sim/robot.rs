//! `omr.Robot`: omr-sim's robot description from keywords, TOML text or a preset.

use omr_sim::SimError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::convert::data::{from_toml, to_toml};
use crate::convert::value_error;
use crate::error::OmrError;
use crate::persist::{self, ROBOT_MAGIC, unseal_text};
use crate::sim::common::{toml_of, unknown_key};

/// A planar omni-directional robot (omr-sim's `Robot`): chassis, wheels, motors, ground.
/// Keyword-only; anything left out is the value of `preset` (default `"walker"`;
/// `omr.Robot.presets()`). `wheels`, `wheel`, `motor`, `ground` and `payload` are dicts in
/// the shape of the scenario file's `[robot]` table, any subset of their keys: they merge
/// into the preset's (`Robot(preset="walker", ground={"rolling_coulomb": 0.0})` changes one
/// coefficient; nested dicts merge, lists replace, and a `wheels` of another `kind` replaces
/// the preset's whole). `name` defaults to the preset's name when `preset` is given, else
/// `"custom"`. A bad value raises `ValueError` naming the field.
#[pyclass(module = "omr._omr", frozen, eq, from_py_object)]
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Robot {
    pub(crate) inner: omr_sim::Robot,
}

#[pymethods]
impl Robot {
    #[new]
    #[pyo3(signature = (*, preset=None, name=None, mass=None, inertia=None, footprint=None, wheels=None, wheel=None, motor=None, ground=None, payload=None))]
    fn new(
        #[pyo3(from_py_with = crate::convert::arg::preset)] preset: Option<String>,
        name: Option<&Bound<'_, PyAny>>,
        mass: Option<&Bound<'_, PyAny>>,
        inertia: Option<&Bound<'_, PyAny>>,
        footprint: Option<&Bound<'_, PyAny>>,
        wheels: Option<&Bound<'_, PyAny>>,
        wheel: Option<&Bound<'_, PyAny>>,
        motor: Option<&Bound<'_, PyAny>>,
        ground: Option<&Bound<'_, PyAny>>,
        payload: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let base = match &preset {
            Some(p) => omr_sim::Robot::preset(p).ok_or_else(|| {
                value_error("preset", format!("unknown preset {p:?}; choose one of {}", omr_sim::PRESETS.join(", ")))
            })?,
            None => omr_sim::Robot::walker(),
        };
        let mut table = match toml_of(&base)? {
            toml::Value::Table(t) => t,
            _ => return Err(OmrError::new_err("robot did not serialize to a table")),
        };
        if name.is_none() && preset.is_none() {
            table.insert("name".into(), toml::Value::String("custom".into()));
        }
        let mut given = toml::Table::new();
        for (key, v) in [
            ("name", name),
            ("mass", mass),
            ("inertia", inertia),
            ("footprint", footprint),
            ("wheels", wheels),
            ("wheel", wheel),
            ("motor", motor),
            ("ground", ground),
            ("payload", payload),
        ] {
            if let Some(v) = v {
                given.insert(key.into(), to_toml(v, key)?);
            }
        }
        omr_sim::overrides::merge(&mut table, given);
        Self::from_table(table)
    }

    /// A preset by name (`omr.Robot.presets()`).
    #[staticmethod]
    fn preset(#[pyo3(from_py_with = crate::convert::arg::name)] name: String) -> PyResult<Self> {
        omr_sim::Robot::preset(&name).map(|inner| Self { inner }).ok_or_else(|| {
            value_error("name", format!("unknown preset {name:?}; choose one of {}", omr_sim::PRESETS.join(", ")))
        })
    }

    /// The preset names.
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        omr_sim::PRESETS.to_vec()
    }

    /// A robot from a TOML table (the scenario file's `[robot]` shape, as `to_toml` writes).
    #[staticmethod]
    fn from_toml(#[pyo3(from_py_with = crate::convert::arg::text)] text: String) -> PyResult<Self> {
        Self::from_text(&text).map_err(|(field, msg)| match field {
            Some(f) => value_error("text", format!("field `{f}`: {msg}")),
            None => value_error("text", msg),
        })
    }

    /// This robot as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(|e| OmrError::new_err(e.to_string()))
    }

    /// Every parameter as nested dicts (the constructor's keywords).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_toml(py, &toml_of(&self.inner)?)
    }

    /// Name, for logs.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Chassis mass, kg.
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass
    }

    /// Chassis yaw inertia, kg m^2.
    #[getter]
    fn inertia(&self) -> f64 {
        self.inner.inertia
    }

    /// Half length and half width of the footprint, m.
    #[getter]
    fn footprint(&self) -> (f64, f64) {
        let [x, y] = self.inner.footprint;
        (x, y)
    }

    /// Wheel radius, m.
    #[getter]
    fn wheel_radius(&self) -> f64 {
        self.inner.wheel.radius
    }

    /// Wheel inertia about the axle, kg m^2.
    #[getter]
    fn wheel_inertia(&self) -> f64 {
        self.inner.wheel.inertia
    }

    /// Number of wheels.
    #[getter]
    fn wheel_count(&self) -> usize {
        self.inner.wheel_count()
    }

    /// This robot as bytes: its TOML text in a versioned, CRC-checked envelope (what
    /// pickling uses). `Robot.from_bytes` rebuilds it.
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &persist::seal_versioned(ROBOT_MAGIC, self.to_toml()?.as_bytes())))
    }

    /// Rebuilds a robot from `to_bytes()`; corrupted, truncated or foreign data raises
    /// `ValueError` naming `data`.
    #[staticmethod]
    fn from_bytes(#[pyo3(from_py_with = crate::convert::arg::data)] data: Vec<u8>) -> PyResult<Self> {
        let text = unseal_text(ROBOT_MAGIC, &data, "omr robot")?;
        Self::from_text(text).map_err(|(_, e)| value_error("data", format!("stored robot refused: {e}")))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let f = slf.get_type().getattr("from_bytes")?;
        Ok((f, (slf.get().to_bytes(slf.py())?,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot(name={:?}, mass={:?}, inertia={:?}, wheels={})",
            self.inner.name,
            self.inner.mass,
            self.inner.inertia,
            self.inner.wheel_count()
        )
    }
}

impl Robot {
    /// A robot from keyword values: refusals name the field (`mass`, `wheel.radius`).
    /// A value of the wrong kind (serde's `invalid type: ...` refusal: a str or a list where a
    /// number goes, a bool for a float) is a `TypeError`, every other refusal a `ValueError`.
    fn from_table(table: toml::Table) -> PyResult<Self> {
        let text = toml::to_string(&table).map_err(|e| value_error("robot", e))?;
        Self::from_text(&text).map_err(|(field, msg)| {
            let field = field.as_deref().unwrap_or("robot");
            if msg.starts_with("invalid type:") {
                crate::convert::type_error(field, msg)
            } else {
                value_error(field, msg)
            }
        })
    }

    /// A robot from TOML text, or the field at fault (when it can be told) and why.
    fn from_text(text: &str) -> Result<Self, (Option<String>, String)> {
        let inner: omr_sim::Robot = toml::from_str(text).map_err(|e| {
            let mut field = e.span().map(|s| field_at(text, s.start));
            // An unknown key is reported at its table: name the key itself (`wheels.colour`).
            if let (Some(f), Some(key)) = (&mut field, unknown_key(e.message()))
                && f != key
                && !f.ends_with(&format!(".{key}"))
            {
                *f = if f.is_empty() { key.to_string() } else { format!("{f}.{key}") };
            }
            // Inside a tagged table (`wheels`, `payload.mount`) serde reports a wrong kind on
            // the table: name the one key of it holding a value of that kind.
            if let Some(f) = &mut field
                && let Ok(given) = toml::from_str::<toml::Value>(text)
                && let Some(key) = wrong_kind_key(&given, f, e.message())
            {
                *f = format!("{f}.{key}");
            }
            (field, e.message().to_string())
        })?;
        // serde fills a fixed-length array from the first entries and ignores the rest: a
        // longer array in the input is refused, naming it (the robot written back has every
        // array at its own length, so a longer one in the input was cut).
        if let (Ok(given), Ok(parsed)) = (toml::from_str::<toml::Value>(text), toml::Value::try_from(&inner)) {
            longer_array("", &given, &parsed).map_or(Ok(()), Err)?;
        }
        inner.validate().map_err(|e| match &e {
            SimError::InvalidParameter { field, .. } => (Some(field.clone()), e.to_string()),
            _ => (None, e.to_string()),
        })?;
        Ok(Self { inner })
    }
}

/// For serde's "invalid type: KIND ..." refusal reported on the table at dotted path
/// `table` of `given`: the only key of that table whose value is of that KIND (for a string,
/// that very string), or `None` when it cannot be told.
fn wrong_kind_key<'a>(given: &'a toml::Value, table: &str, msg: &str) -> Option<&'a str> {
    let rest = msg.strip_prefix("invalid type: ")?;
    let kind = ["string", "integer", "floating point", "boolean", "sequence", "map"]
        .into_iter()
        .find(|k| rest.starts_with(k))?;
    let t = table.split('.').try_fold(given, |v, k| v.get(k))?.as_table()?;
    let matches = |v: &toml::Value| match v {
        toml::Value::String(s) => kind == "string" && rest.starts_with(&format!("string {s:?}")),
        toml::Value::Integer(_) => kind == "integer",
        toml::Value::Float(_) => kind == "floating point",
        toml::Value::Boolean(_) => kind == "boolean",
        toml::Value::Array(_) => kind == "sequence",
        toml::Value::Table(_) => kind == "map",
        toml::Value::Datetime(_) => false,
    };
    let mut found = t.iter().filter(|(_, v)| matches(v)).map(|(k, _)| k.as_str());
    match (found.next(), found.next()) {
        (Some(k), None) => Some(k),
        _ => None,
    }
}

/// The first array of `given` (at its dotted path) that is longer than the same array in
/// `parsed`, the value serde made of it, with the refusal's field and message.
fn longer_array(path: &str, given: &toml::Value, parsed: &toml::Value) -> Option<(Option<String>, String)> {
    let join =
        |k: &dyn std::fmt::Display, sep: &str| if path.is_empty() { k.to_string() } else { format!("{path}{sep}{k}") };
    match (given, parsed) {
        (toml::Value::Table(g), toml::Value::Table(p)) => {
            g.iter().find_map(|(k, v)| p.get(k).and_then(|pv| longer_array(&join(k, "."), v, pv)))
        }
        (toml::Value::Array(g), toml::Value::Array(p)) if g.len() > p.len() => {
            Some((Some(path.to_string()), format!("{} values given, expected exactly {}", g.len(), p.len())))
        }
        (toml::Value::Array(g), toml::Value::Array(p)) => {
            g.iter().zip(p).enumerate().find_map(|(i, (gv, pv))| longer_array(&format!("{path}[{i}]"), gv, pv))
        }
        _ => None,
    }
}

/// The dotted path of the TOML key on the line holding byte `at` of `text` (`wheel.radius`
/// for `radius = ...` under `[wheel]`; `wheels` for the header line `[wheels]` itself), as
/// the user wrote it in a dict.
fn field_at(text: &str, at: usize) -> String {
    let before = text.get(..at).unwrap_or(text);
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text.get(line_start..).and_then(|l| l.lines().next()).unwrap_or("").trim();
    let header = |l: &str| l.strip_prefix('[').map(|h| h.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    if let Some(table) = header(line) {
        return table;
    }
    let key = line.split_once('=').map_or(line, |(k, _)| k).trim().trim_matches('"');
    match before.get(..line_start).unwrap_or("").lines().rev().find_map(|l| header(l.trim())) {
        Some(table) => format!("{table}.{key}"),
        None => key.to_string(),
    }
}
