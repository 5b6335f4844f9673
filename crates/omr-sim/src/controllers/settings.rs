//! The overrides a scenario gives its controller ([`ControllerSettings`], the `[controller]`
//! table of a scenario file) and their validation.

use serde::{Deserialize, Serialize};

use omr_core::nalgebra::Vector3;
use omr_core::{Config, PdAssist};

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

/// `config` with the scenario's overrides applied, validated (errors name `controller.<field>`).
pub fn configure(mut config: Config<f64>, s: &ControllerSettings) -> Result<Config<f64>, BuildError> {
    let v = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
    if let Some(x) = s.kd {
        config.kd = v(x);
    }
    if let Some(x) = s.lam {
        config.lam = v(x);
    }
    if let Some(x) = s.gamma {
        config.gamma = v(x);
    }
    if let Some(x) = s.zeta {
        config.zeta = x;
    }
    if let Some(x) = s.eps_n {
        config.eps_n = x;
    }
    if let Some(x) = s.d_b {
        config.d_b = x;
    }
    if let Some(x) = s.boundary_layer {
        config.boundary_layer = x;
    }
    if let Some(x) = s.w_max {
        config.w_max = x;
    }
    if let Some(x) = s.width {
        config.width = x;
    }
    if let Some(pd) = &mut config.pd {
        let d = PdAssist::<f64>::default();
        *pd = PdAssist {
            kp: s.pd_kp.map(v).unwrap_or(d.kp),
            kv: s.pd_kv.map(v).unwrap_or(d.kv),
            fade: s.pd_fade.unwrap_or(d.fade),
        };
    }
    config.validate().map_err(|e| BuildError::invalid(format!("controller.{}", e.field()), e.to_string()))?;
    Ok(config)
}
