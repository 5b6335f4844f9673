//! The controller's configuration as a plain C struct (`omr_config_f32` / `_f64`), its
//! conversion to and from omr-core's `Config`, and the paper's config.

use core::ffi::CStr;

use omr_core::nalgebra::SVector;
use omr_core::{Config, ConfigError, Divergence, Dormancy, DtPolicy, INPUTS, PdAssist, Real};

use crate::status::{c_field, omr_status};
use crate::{a3, v3};

/// `dt_policy`: a `dt` above `dt_max` runs as `dt_max` (flagged `OMR_FAULT_DT_ABOVE_MAX`).
pub const OMR_DT_CLAMP: u32 = 0;
/// `dt_policy`: a `dt` above `dt_max` is refused (zero wrench, state unchanged).
pub const OMR_DT_REFUSE: u32 = 1;

/// Entries of the network input `X = [dv_r, v_r, v, q]` (the length of `input_scale`).
pub const OMR_INPUTS: usize = 12;

const _: () = assert!(OMR_INPUTS == INPUTS);

/// The parallel PD assist of the learning stage: `tau += beta(t) J^T (kp e + kv de)`,
/// `beta` fading from 1 to 0 over the first `fade` seconds of operation.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_pd<T> {
    /// Proportional gain on `e`, per axis `[x, y, phi]`. Units: N/m, N/m, N m/rad.
    /// Default `[400, 400, 200]`. Finite, `>= 0`.
    pub kp: [T; 3],
    /// Derivative gain on `de`, per axis. Units: N/(m/s), N/(m/s), N m/(rad/s).
    /// Default `[100, 100, 50]`. Finite, `>= 0`.
    pub kv: [T; 3],
    /// Fade-out time. Units: s. Default `10`. Finite, `> 0`.
    pub fade: T,
}

/// The divergence monitor: when `||s||` stays above `s_bound` for `window` seconds, the
/// online network is reset to the prior.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_divergence<T> {
    /// Threshold on `||s||`. Units: m/s (mixed with rad/s for the heading). Default `1`.
    /// Finite, `> 0`.
    pub s_bound: T,
    /// How long `||s||` must stay above the threshold. Units: s. Default `0.5`.
    /// Finite, `> 0`.
    pub window: T,
}

/// Dormant neurons (omr-core's `Dormancy`: the rules are documented there).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_dormancy<T> {
    /// Activation below which an awake neuron counts as far. Unitless, in `[0, 1)`.
    /// Default `0.35`.
    pub activation_threshold: T,
    /// Seconds a neuron must stay far before it sleeps. Units: s. Default `0.5`.
    /// Finite, `>= 0`.
    pub sleep_after: T,
    /// Sleeping neurons tested for waking per step. Unitless count. Default `4`.
    pub wake_checks: u32,
    /// Largest awake activation below which the input counts as novel. Unitless, in
    /// `[0, 1]`. Default `0.96`; 0 disables placing neurons.
    pub novelty_threshold: T,
    /// Smallest `||s||` at which novelty places a neuron. Units: m/s. Default `0.01`.
    pub s_floor: T,
    /// A placed neuron's width is `width_factor` times the distance to the nearest
    /// center. Unitless. Default `3`. `> 0`.
    pub width_factor: T,
    /// Smallest width of a placed neuron. Units: scaled input units. Default `0.3`. `> 0`.
    pub min_width: T,
    /// Largest width of a placed neuron. Units: scaled input units. Default `3`.
    /// `>= min_width`.
    pub max_width: T,
}

/// Everything that parameterizes a controller (omr-core's `Config`). Three-entry arrays
/// are diagonals of gain matrices in the order `[x, y, phi]` (or `[Fx, Fy, Mz]`).
/// Start from `omr_config_f32_paper()` / `omr_config_f64_paper()` and change fields.
///
/// The options (`pd`, `divergence`, `dormancy`) are an enable flag (0 off, 1 on; any
/// other value is refused with `OMR_CONFIG_BAD_FLAG`) plus their fields, which are read
/// only when the flag is 1. The paper config has every option off and their fields at
/// omr-core's defaults, so setting a flag to 1 enables an option with its defaults.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct omr_config<T> {
    /// Feedback gain `Kd` (eq. 17). Units: N/(m/s), N/(m/s), N m/(rad/s).
    /// Default `[200, 200, 100]`. Finite, `>= 0`.
    pub kd: [T; 3],
    /// Filtered-error slope `lambda` (eq. 7). Units: 1/s. Default `[0.5, 0.5, 0.5]`.
    /// Finite, `>= 0`.
    pub lam: [T; 3],
    /// Adaptation gain `Gamma` (eq. 19), per network output. Units: (N per unit of `s_b`)
    /// per second. Default `[200, 200, 100]`. Finite, `>= 0`; 0 freezes that output.
    pub gamma: [T; 3],
    /// e-modification leakage `zeta` (eq. 19). Unitless (per unit of `||s||`).
    /// Default `0.01`. Finite, `>= 0`.
    pub zeta: T,
    /// Bound `eps_N` on the approximation error, used by the robust term. Units: N.
    /// Default `0.5`. Finite, `>= 0`.
    pub eps_n: T,
    /// Bound `d_B` on the disturbance, used by the robust term. Units: N. Default `5`.
    /// Finite, `>= 0`, and `eps_n + d_b` finite.
    pub d_b: T,
    /// Boundary layer `delta` of the robust term. Units: m/s. Default `0.05`; 0 is the
    /// paper's discontinuous term. Finite, `>= 0`.
    pub boundary_layer: T,
    /// Bound `W_max` on `||W||_F`, enforced after every update. Units: N.
    /// Default `+inf` (no bound). At least machine epsilon; `+inf` allowed, NaN not.
    pub w_max: T,
    /// Element-wise scale of the network input `X = [dv_r, v_r, v, q]`. Unitless.
    /// Default all `1`. Finite, `>= 0`; 0 removes that input.
    pub input_scale: [T; OMR_INPUTS],
    /// Initial width `sigma` of every neuron. Units: scaled input units. Default `1`.
    /// Finite, `> 0`.
    pub width: T,
    /// Initial centers are uniform in `[-center_range, center_range]` per scaled input
    /// coordinate. Units: scaled input units. Default `1`. Finite, `>= 0`.
    pub center_range: T,
    /// Seed of the generator that places the initial centers. Unitless. Default `0`.
    /// Any value.
    pub seed: u64,
    /// Largest `dt` a step accepts unchanged. Units: s. Default `0.05`. Finite, `> 0`.
    pub dt_max: T,
    /// What a step does with `dt > dt_max`: `OMR_DT_CLAMP` (0, default) or
    /// `OMR_DT_REFUSE` (1).
    pub dt_policy: u32,
    /// Leak the online weights toward the prior's instead of toward zero: 0 (default) or 1.
    pub leak_to_prior: u8,
    /// Parallel PD assist (`pd`): 0 off (default) or 1 on.
    pub pd_enabled: u8,
    /// Divergence monitor (`divergence`): 0 off (default) or 1 on.
    pub divergence_enabled: u8,
    /// Dormant neurons (`dormancy`): 0 off (default) or 1 on.
    pub dormancy_enabled: u8,
    /// The PD assist's gains, read when `pd_enabled` is 1.
    pub pd: omr_pd<T>,
    /// The divergence monitor's settings, read when `divergence_enabled` is 1.
    pub divergence: omr_divergence<T>,
    /// The dormancy settings, read when `dormancy_enabled` is 1.
    pub dormancy: omr_dormancy<T>,
}

pub(crate) fn flag(field: &'static CStr, x: u8) -> Result<bool, (omr_status, &'static CStr)> {
    match x {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err((omr_status::OMR_CONFIG_BAD_FLAG, field)),
    }
}

pub(crate) fn config_error(e: ConfigError) -> (omr_status, &'static CStr) {
    let status = match e {
        ConfigError::NotFinite { .. } => omr_status::OMR_CONFIG_NOT_FINITE,
        ConfigError::Negative { .. } => omr_status::OMR_CONFIG_NEGATIVE,
        ConfigError::NotPositive { .. } => omr_status::OMR_CONFIG_NOT_POSITIVE,
        ConfigError::OutOfRange { .. } => omr_status::OMR_CONFIG_OUT_OF_RANGE,
        ConfigError::TooLarge { .. } => omr_status::OMR_CONFIG_TOO_LARGE,
        ConfigError::AboveOther { .. } => omr_status::OMR_CONFIG_ABOVE_OTHER,
        _ => omr_status::OMR_OTHER,
    };
    (status, c_field(e.field()))
}

impl<T: Real> omr_config<T> {
    /// The C view of an omr-core config: options that are off carry omr-core's defaults.
    pub fn from_config(c: &Config<T>) -> Self {
        let pd = c.pd.unwrap_or_default();
        let dv = c.divergence.unwrap_or_default();
        let dm = c.dormancy.unwrap_or_default();
        Self {
            kd: a3(c.kd),
            lam: a3(c.lam),
            gamma: a3(c.gamma),
            zeta: c.zeta,
            eps_n: c.eps_n,
            d_b: c.d_b,
            boundary_layer: c.boundary_layer,
            w_max: c.w_max,
            input_scale: c.input_scale.into(),
            width: c.width,
            center_range: c.center_range,
            seed: c.seed,
            dt_max: c.dt_max,
            dt_policy: match c.dt_policy {
                DtPolicy::Refuse => OMR_DT_REFUSE,
                _ => OMR_DT_CLAMP,
            },
            leak_to_prior: u8::from(c.leak_to_prior),
            pd_enabled: u8::from(c.pd.is_some()),
            divergence_enabled: u8::from(c.divergence.is_some()),
            dormancy_enabled: u8::from(c.dormancy.is_some()),
            pd: omr_pd { kp: a3(pd.kp), kv: a3(pd.kv), fade: pd.fade },
            divergence: omr_divergence { s_bound: dv.s_bound, window: dv.window },
            dormancy: omr_dormancy {
                activation_threshold: dm.activation_threshold,
                sleep_after: dm.sleep_after,
                wake_checks: u32::try_from(dm.wake_checks).unwrap_or(u32::MAX),
                novelty_threshold: dm.novelty_threshold,
                s_floor: dm.s_floor,
                width_factor: dm.width_factor,
                min_width: dm.min_width,
                max_width: dm.max_width,
            },
        }
    }

    /// The omr-core config this C config describes, refusing a flag or `dt_policy` that
    /// is out of its range with the field's name. The numbers are validated by
    /// `Controller::new`.
    pub fn to_config(&self) -> Result<Config<T>, (omr_status, &'static CStr)> {
        let dt_policy = match self.dt_policy {
            OMR_DT_CLAMP => DtPolicy::Clamp,
            OMR_DT_REFUSE => DtPolicy::Refuse,
            _ => return Err((omr_status::OMR_CONFIG_BAD_FLAG, c"dt_policy")),
        };
        let leak_to_prior = flag(c"leak_to_prior", self.leak_to_prior)?;
        let pd = flag(c"pd_enabled", self.pd_enabled)?.then_some(PdAssist {
            kp: v3(self.pd.kp),
            kv: v3(self.pd.kv),
            fade: self.pd.fade,
        });
        let divergence = flag(c"divergence_enabled", self.divergence_enabled)?
            .then_some(Divergence { s_bound: self.divergence.s_bound, window: self.divergence.window });
        let d = &self.dormancy;
        let dormancy = flag(c"dormancy_enabled", self.dormancy_enabled)?.then_some(Dormancy {
            activation_threshold: d.activation_threshold,
            sleep_after: d.sleep_after,
            // u32 always fits the usize of the targets omr supports (at least 32 bits).
            wake_checks: usize::try_from(d.wake_checks).unwrap_or(usize::MAX),
            novelty_threshold: d.novelty_threshold,
            s_floor: d.s_floor,
            width_factor: d.width_factor,
            min_width: d.min_width,
            max_width: d.max_width,
        });
        Ok(Config {
            kd: v3(self.kd),
            lam: v3(self.lam),
            gamma: v3(self.gamma),
            zeta: self.zeta,
            eps_n: self.eps_n,
            d_b: self.d_b,
            boundary_layer: self.boundary_layer,
            w_max: self.w_max,
            input_scale: SVector::from(self.input_scale),
            width: self.width,
            center_range: self.center_range,
            seed: self.seed,
            dt_max: self.dt_max,
            dt_policy,
            leak_to_prior,
            pd,
            divergence,
            dormancy,
        })
    }
}

/// The paper's config with `float` scalars (omr-core's `Config::paper()`): `Kd = [200,
/// 200, 100]`, `lambda = 0.5`, `Gamma = [200, 200, 100]`, widths 1, every option off
/// (their fields at the defaults). Use it with 25 neurons (`omr_f32k25`).
#[unsafe(no_mangle)]
pub extern "C" fn omr_config_f32_paper() -> omr_config<f32> {
    omr_config::from_config(&Config::paper())
}

/// The paper's config with `double` scalars; see `omr_config_f32_paper`.
#[unsafe(no_mangle)]
pub extern "C" fn omr_config_f64_paper() -> omr_config<f64> {
    omr_config::from_config(&Config::paper())
}
