//! The overrides a scenario gives its controller ([`ControllerSettings`], the `[controller]`
//! table of a scenario file) and their validation.

use serde::{Deserialize, Serialize};

use omr_core::{Config, DtPolicy, FieldValue};

use super::error::BuildError;

/// Controller overrides. Every field is optional; what is set replaces the controller's
/// own default (`Config::paper()` or `Config::improved()` of omr-core). `kd` and `lam` apply
/// to every controller (so `pd` and `ct` use the same feedback), the rest to the RBF ones.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSettings {
    /// Feedback gain `Kd`, per axis.
    pub kd: Option<[f64; 3]>,
    /// Filtered-error slope `lambda`, 1/s.
    pub lam: Option<[f64; 3]>,
    /// Adaptation gain `Gamma`, per output.
    pub gamma: Option<[f64; 3]>,
    /// e-modification leakage `zeta`.
    pub zeta: Option<f64>,
    /// Approximation-error bound `eps_N` of the robust term, N.
    pub eps_n: Option<f64>,
    /// Disturbance bound `d_B` of the robust term, N.
    pub d_b: Option<f64>,
    /// Boundary layer of the robust term, m/s (0: the paper's discontinuous term).
    pub boundary_layer: Option<f64>,
    /// Bound on `||W||_F`.
    pub w_max: Option<f64>,
    /// Neuron width `sigma` (scaled input units).
    pub width: Option<f64>,
    /// PD assist proportional gain (`rbf`).
    pub pd_kp: Option<[f64; 3]>,
    /// PD assist derivative gain (`rbf`).
    pub pd_kv: Option<[f64; 3]>,
    /// PD assist fade time, s (`rbf`).
    pub pd_fade: Option<f64>,
    /// Speed scale of the network inputs `[m/s, m/s, rad/s]` (`rbf`; see [`crate::controllers::rbf`]).
    pub velocity_scale: Option<[f64; 3]>,
    /// Acceleration scale of the network inputs `[m/s^2, m/s^2, rad/s^2]`.
    pub acceleration_scale: Option<[f64; 3]>,
    /// The whole 12-entry input scale `[dv_r, v_r, v, q]`, instead of the two above.
    pub input_scale: Option<[f64; 12]>,
    /// The wheel monitor of `rbf` (omr-core's `WheelMonitor`: a motor failure nobody
    /// reports, detected and taken out of the allocation, with its null-space probe on the
    /// wheel torques). Default on; `false` is `rbf` without it, as before 2026-12-25
    /// (crates/omr-lab/examples/detector_study.rs measures it).
    pub monitor: Option<bool>,
    /// Whether `rbf` adds the nominal model's Coulomb rolling resistance at `v_r` to its
    /// wrench (omr-core's `step_with_model`; see [`crate::controllers::rbf`]). Default on;
    /// `false` is the network alone, as before 2026-12-25.
    pub coulomb_model: Option<bool>,
    /// The disturbance box the monitor assumes, N, N, N m (default
    /// [`MONITOR_DISTURBANCE`](crate::controllers::monitor::MONITOR_DISTURBANCE), the paper's fig. 4 bound).
    pub monitor_disturbance: Option<[f64; 3]>,
}

impl ControllerSettings {
    /// Checks the scales (the gains are checked by omr-core when a controller is built).
    pub fn validate(&self) -> Result<(), BuildError> {
        let pos3 = |f: &str, x: &Option<[f64; 3]>| match x {
            Some(a) => match a.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                Some(k) => Err(BuildError::invalid(format!("controller.{f}[{k}]"), "must be positive and finite")),
                None => Ok(()),
            },
            None => Ok(()),
        };
        pos3("velocity_scale", &self.velocity_scale)?;
        if let Some(a) = &self.monitor_disturbance {
            if let Some(k) = a.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(BuildError::invalid(
                    format!("controller.monitor_disturbance[{k}]"),
                    "must be finite, >= 0",
                ));
            }
        }
        pos3("acceleration_scale", &self.acceleration_scale)?;
        if let Some(a) = &self.input_scale {
            if let Some(k) = a.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(BuildError::invalid(format!("controller.input_scale[{k}]"), "must be finite, >= 0"));
            }
        }
        // The gains through omr-core's own validation, on both base configs.
        configure(omr_core::Config::paper(), self)?;
        configure(omr_core::Config::improved(), self)?;
        Ok(())
    }
}

/// The settings that are the simulator's own (the input scaling of [`crate::controllers::rbf`]),
/// not fields of omr-core's `Config`.
const SIM_ONLY: [&str; 5] = ["velocity_scale", "acceleration_scale", "monitor", "monitor_disturbance", "coulomb_model"];

/// The settings key of a `Config` field: its path with `_` for `.` (`pd.kp` is `pd_kp`).
fn settings_key(path: &str) -> String {
    path.replace('.', "_")
}

/// `config` with the scenario's overrides applied, validated (errors name `controller.<field>`).
///
/// Each set field of `s` is written into the `Config` field of the same name through
/// omr-core's list of fields (`Config::try_for_each_field_mut`), so nothing here names a
/// field; an option's fields (`pd_kp`, ...) apply only when the base has that option on.
pub fn configure(mut config: Config<f64>, s: &ControllerSettings) -> Result<Config<f64>, BuildError> {
    // The set fields only (toml leaves out `None`).
    let mut given = toml::Table::try_from(s)
        .map_err(|e| BuildError::invalid("controller", format!("cannot be read as a table: {e}")))?;
    config.try_for_each_field_mut(|path, value| {
        let key = settings_key(path);
        match given.remove(&key) {
            Some(v) => write_field(value, &v).map_err(|why| BuildError::invalid(format!("controller.{key}"), why)),
            None => Ok(()),
        }
    })?;
    if let Some(key) = given.keys().find(|k| !SIM_ONLY.contains(&k.as_str())) {
        return Err(BuildError::invalid(format!("controller.{key}"), "is not a field of the controller's Config"));
    }
    config.validate().map_err(|e| BuildError::invalid(format!("controller.{}", e.field()), e.to_string()))?;
    Ok(config)
}

/// Writes a TOML value into one field of a `Config`, or says why it does not fit.
fn write_field(field: FieldValue<'_, f64>, v: &toml::Value) -> Result<(), String> {
    use toml::Value as V;
    let real = |v: &V| match v {
        V::Float(x) => Ok(*x),
        V::Integer(n) => Ok(*n as f64),
        other => Err(format!("expected a number, got {}", other.type_str())),
    };
    let count = |v: &V| match v {
        V::Integer(n) if *n >= 0 => Ok(*n as u64),
        other => Err(format!("expected a non-negative integer, got {other}")),
    };
    let flag = |v: &V| v.as_bool().ok_or_else(|| format!("expected true or false, got {}", v.type_str()));
    match field {
        FieldValue::Reals(r) => match v {
            V::Array(a) if a.len() == r.len() => {
                for (x, e) in r.iter_mut().zip(a) {
                    *x = real(e)?;
                }
            }
            V::Array(a) => return Err(format!("expected {} numbers, got {}", r.len(), a.len())),
            one if r.len() == 1 => r[0] = real(one)?,
            other => return Err(format!("expected an array of {} numbers, got {}", r.len(), other.type_str())),
        },
        FieldValue::Count(n) => *n = usize::try_from(count(v)?).map_err(|_| "out of range".to_string())?,
        FieldValue::Seed(s) => *s = count(v)?,
        FieldValue::Flag(b) | FieldValue::Present(b) => *b = flag(v)?,
        FieldValue::Policy(p) => {
            *p = match v.as_str() {
                Some("clamp") => DtPolicy::Clamp,
                Some("refuse") => DtPolicy::Refuse,
                _ => return Err(format!("expected \"clamp\" or \"refuse\", got {v}")),
            }
        }
    }
    Ok(())
}
