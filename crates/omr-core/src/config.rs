//! Controller configuration: a plain struct with documented units and defaults,
//! validated once by [`Controller::new`](crate::Controller::new).

use core::fmt;

use nalgebra::{SVector, Vector3};

use crate::Real;
use crate::network::INPUTS;

pub(crate) mod fields;

/// What [`Controller::step`](crate::Controller::step) does with a `dt` above
/// [`Config::dt_max`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DtPolicy {
    /// Run the step with `dt = dt_max` and set [`Faults::DT_ABOVE_MAX`](crate::Faults::DT_ABOVE_MAX).
    /// A missed deadline then costs one bounded update instead of one huge one.
    #[default]
    Clamp,
    /// Refuse the step: zero wrench, state unchanged,
    /// [`Faults::DT_ABOVE_MAX`](crate::Faults::DT_ABOVE_MAX) and
    /// [`Faults::REJECTED`](crate::Faults::REJECTED).
    Refuse,
}

/// The parallel PD controller of the learning stage (paper section III.B):
/// `tau += beta(t) J^T (kp e + kv de)`.
///
/// `beta` fades smoothly from 1 to 0 over the first `fade` seconds of operation (the sum
/// of the `dt` of accepted steps): `beta = (1 + cos(pi t / fade)) / 2` for `t < fade`,
/// 0 after. The cosine shape has zero slope at both ends, so the hand-over to the
/// network adds no kink to the wrench.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdAssist<T: Real> {
    /// Proportional gain on `e`, per axis. Units: N/m, N/m, N m/rad. Default `[400, 400, 200]`.
    /// Must be finite and `>= 0`.
    pub kp: Vector3<T>,
    /// Derivative gain on `de`, per axis. Units: N/(m/s), N/(m/s), N m/(rad/s).
    /// Default `[100, 100, 50]`. Must be finite and `>= 0`.
    pub kv: Vector3<T>,
    /// Fade-out time. Units: s. Default `10`. Must be finite and `> 0`.
    pub fade: T,
}

impl<T: Real> Default for PdAssist<T> {
    fn default() -> Self {
        let t = T::of;
        Self {
            kp: Vector3::new(t(400.0), t(400.0), t(200.0)),
            kv: Vector3::new(t(100.0), t(100.0), t(50.0)),
            fade: t(10.0),
        }
    }
}

/// A divergence monitor: when `||s||` stays above `s_bound` for `window` seconds, the
/// online network (B) is reset to the prior (A), the known-good offline fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Divergence<T: Real> {
    /// Threshold on `||s||`. Units: m/s (mixed with rad/s for the heading). Default `1`.
    /// Must be finite and `> 0`.
    pub s_bound: T,
    /// How long `||s||` must stay above the threshold. Units: s. Default `0.5`.
    /// Must be finite and `> 0`.
    pub window: T,
}

impl<T: Real> Default for Divergence<T> {
    fn default() -> Self {
        Self { s_bound: T::one(), window: T::of(0.5) }
    }
}

/// Dormant neurons (paper section III.B): the hidden layer is a fixed pool of `K` slots;
/// a sleeping neuron outputs 0, is not updated and keeps its weights; it is never deleted.
///
/// Rules, applied after every accepted step, in this order:
/// 1. **Far.** An awake neuron with `phi_i < activation_threshold` outputs 0 and is not
///    updated in this step (no learning, no leak).
/// 2. **Sleep.** An awake neuron that has been far for `sleep_after` seconds sleeps: it
///    leaves the computed set, so its distance and `exp` are no longer evaluated.
/// 3. **Wake.** Each step the next `wake_checks` sleeping neurons in the cyclic order of
///    their ids ([`neuron_ids`](crate::Controller::neuron_ids)) have their distance
///    tested; one that the input has come near (`phi_i >= activation_threshold`) wakes
///    with the weights it had. The order of the ids does not change when neurons move,
///    so while none falls asleep every sleeping neuron is tested within
///    `ceil(asleep / wake_checks)` steps.
/// 4. **Novelty** (a resource-allocating network). When no awake neuron reaches
///    `novelty_threshold` and `||s|| >= s_floor`: every sleeping neuron is tested and the
///    nearest one within reach wakes; if none is, a slot is placed at the input `x` —
///    a never-used slot first (one whose activation never reached the threshold), else the
///    sleeping slot idle the longest. Its width is `width_factor` times the distance to
///    the nearest other center, clamped to `[min_width, max_width]`; its weights and its
///    leak target start at 0.
///
/// With `activation_threshold = 0` and `novelty_threshold = 0` nothing is ever far,
/// asleep or placed, and the step is bit-identical to the plain law.
///
/// **The prior's neurons are pinned.** With [`Controller::from_prior`](crate::Controller::from_prior),
/// every neuron with a non-zero prior weight (all of them for a network from
/// [`fit`](crate::fit::fit)) is never far, never asleep and never re-placed by novelty;
/// the rules above apply to the other slots (zero prior weights), and while any neuron is
/// pinned the far mask of rule 1 is off for every awake row (the pinned ones need every
/// activation; unpinned rows still fall asleep by rule 2). Why: an offline fit is a joint
/// least-squares solution with large weights of both signs on overlapping neurons
/// (`||W_A||_F = 264` for the 25-neuron fit of `tests/it/pretrained.rs`), so a neuron at
/// activation 0.2 can carry tens of newtons of it; masking it changes the function that was
/// fitted, and re-placing it throws its weights away. Measured before the pinning
/// (`Config::improved()` from that fit, eq. 35, 100 s, RMS / max after 20 s): 2.35 / 14.4 mm
/// with these defaults against 0.36 / 0.97 mm with dormancy off; with novelty off still
/// 2.02 mm (the far mask alone), with `activation_threshold` 0.1 0.36 mm; novelty re-placed
/// two fitted neurons in the first 0.6 s. Pinned, the run is bit-identical to dormancy off
/// (`tests/tests/it/regression_prior_dormancy.rs`). A controller from
/// [`Controller::new`](crate::Controller::new) (zero weights) pins nothing.
///
/// The weight bound `w_max` (step 13) is on the whole `W`, sleeping rows included: when
/// an update takes `||W||_F` above it, every weight is scaled, the sleeping ones too (the
/// only change a sleeping neuron's weights ever see).
///
/// The pool is kept ordered with the awake neurons first, so the hot loops run over a
/// prefix: moving neurons permutes the rows of `centers`, `widths`, `weights` and of the
/// prior alike. [`Controller::neuron_ids`](crate::Controller::neuron_ids) gives each row's
/// permanent id.
///
/// # The defaults
///
/// Tuned in closed loop on the independent plant of the workspace tests (walker, 1 kHz,
/// the bounded random disturbance; eq. 35 and the figure-eight, seeds 1-4, K = 25, 100,
/// 400; `cargo run --release -p omr-tests --features omr-core/std --example
/// dormancy_tuning`), against the same `Config::paper()` with every neuron awake, which is
/// what [`Config::improved`](crate::Config::improved) pairs them with. A high
/// `activation_threshold` (0.35) keeps only the neurons near the input awake and computed;
/// a high `novelty_threshold` (0.96) wakes or places a neuron whenever none responds
/// strongly while `||s|| >= s_floor`, and `width_factor` 3 within `[0.3, 3]` makes a
/// placed neuron wide. In those runs about six neurons were placed in 100 s (the first in
/// the first step, at `max_width`; the others when `||s||` reached `s_floor`), and the
/// wide placed neurons carry most of the learning. Results (BENCHMARKS.md, "Dormant
/// neurons"): at K = 400, 1.8-3.4 % of the pool awake on average (at most 7.5 %), a
/// position error after the transient of 0.48-0.66 of the all-awake one (worst seed
/// 0.70), a step 4-5 times cheaper on the benchmark's recorded inputs; at K = 25 and 100
/// the error is 0.12-0.25 of all-awake.
///
/// What that comparison flatters: `Config::paper()`'s width 1 suits this plant badly. An
/// all-awake network with `width` 2-3 tracks 8-36 times better than it (5-17 times
/// better than these defaults; halving the `dv_r` and `q` inputs alone gains 2.6-3.4 times),
/// and against that network no setting found keeps the error within 10 % with a quarter
/// of the pool awake: wide neurons are near the input everywhere, so the far mask either
/// cuts neurons that matter or cuts few. Retune the thresholds with the widths.
///
/// Sensitivities seen: `novelty_threshold` matters most (0.2-0.4: worse than all awake;
/// 0.85-0.98: better); `activation_threshold` trades awake neurons for a little accuracy
/// (0.2-0.4 all beat all-awake); `sleep_after` (0.2-2 s) and `wake_checks` (2-8) change
/// neither error nor awake count much, and each wake check costs a distance on a cold row;
/// `s_floor` is a cliff: at 0.03 m/s only the first neuron is placed and the error is
/// 1.6-2.2 times all-awake. The defaults before this tuning (0.01, 0.2, width factor 1 in
/// `[0.05, 5]`, 8 checks) kept 80 % of the pool awake and a step cost more than with no
/// dormancy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dormancy<T: Real> {
    /// Activation below which an awake neuron counts as far. Unitless, in `[0, 1)`.
    /// Default `0.35`.
    pub activation_threshold: T,
    /// Seconds a neuron must stay far before it sleeps. Units: s. Default `0.5`.
    /// Must be finite and `>= 0`.
    pub sleep_after: T,
    /// Sleeping neurons tested for waking per step. Default `4`.
    pub wake_checks: usize,
    /// Largest awake activation below which the input counts as novel. Unitless, in
    /// `[0, 1]`. Default `0.96`; 0 disables placing neurons.
    pub novelty_threshold: T,
    /// Smallest `||s||` at which novelty places a neuron. Units: m/s. Default `0.01`.
    pub s_floor: T,
    /// New width = `width_factor` x distance to the nearest center. Default `3`. `> 0`.
    pub width_factor: T,
    /// Smallest width of a placed neuron, scaled input units. Default `0.3`. `> 0`.
    pub min_width: T,
    /// Largest width of a placed neuron, scaled input units. Default `3`. `>= min_width`.
    pub max_width: T,
}

impl<T: Real> Default for Dormancy<T> {
    fn default() -> Self {
        let t = T::of;
        Self {
            activation_threshold: t(0.35),
            sleep_after: t(0.5),
            wake_checks: 4,
            novelty_threshold: t(0.96),
            s_floor: t(0.01),
            width_factor: t(3.0),
            min_width: t(0.3),
            max_width: t(3.0),
        }
    }
}

/// Everything that parameterizes the controller. Three-entry vectors are the diagonals
/// of diagonal gain matrices, in the order `[x, y, phi]` (or `[Fx, Fy, Mz]` for outputs).
///
/// The defaults are [`Config::paper`]: the gains of the paper's simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config<T: Real> {
    /// Feedback gain `Kd` of eq. 17, per axis. Units: N/(m/s), N/(m/s), N m/(rad/s).
    /// Default `[200, 200, 100]`. Must be finite, `>= 0` and at most [`GAIN_MAX`].
    pub kd: Vector3<T>,
    /// Filtered-error slope `lambda` of eq. 7, per axis. Units: 1/s.
    /// Default `[0.5, 0.5, 0.5]`. Must be finite, `>= 0` and at most [`GAIN_MAX`].
    pub lam: Vector3<T>,
    /// Adaptation gain `Gamma` of eq. 19, one entry per network output, applied from the
    /// right. Units: (N per unit of `s_b`) per second. Default `[200, 200, 100]`.
    /// Must be finite and `>= 0`; 0 freezes that output's weights.
    pub gamma: Vector3<T>,
    /// e-modification leakage `zeta` of eq. 19. Unitless (per unit of `||s||`).
    /// Default `0.01`. Must be finite and `>= 0`.
    pub zeta: T,
    /// Bound `eps_N` on the network's approximation error (assumption 3), used by the
    /// robust term. Units: N. Default `0.5`. Must be finite and `>= 0`.
    pub eps_n: T,
    /// Bound `d_B` on the disturbance, used by the robust term. Units: N.
    /// Default `5.0`. Must be finite and `>= 0`.
    pub d_b: T,
    /// Boundary layer `delta` of the robust term: below `||s_b|| = delta` the term is
    /// linear in `s_b` instead of a unit vector, which stops chattering. Units: m/s.
    /// Default `0.05` ([`Config::improved`]: `0.01`); `0` is the paper's discontinuous
    /// term. Must be finite and `>= 0`.
    pub boundary_layer: T,
    /// Bound `W_max` on `||W||_F` (assumption 2), enforced after every update by scaling.
    /// Units: N. Default `+inf` (no bound). Must be at least machine epsilon (a smaller
    /// bound cannot be enforced in floating point); `+inf` is allowed, NaN is not.
    pub w_max: T,
    /// Element-wise scale applied to the 12-entry network input `X = [dv_r, v_r, v, q]`
    /// before the hidden layer. Unitless multipliers. Default all `1`.
    /// Must be finite and `>= 0`; 0 removes that input.
    pub input_scale: SVector<T, INPUTS>,
    /// Initial width `sigma` of every Gaussian neuron, in scaled input units.
    /// Default `1` (the paper). Must be finite and `> 0`.
    pub width: T,
    /// Initial centers are drawn uniformly from `[-center_range, center_range]` in every
    /// scaled input coordinate. Default `1`. Must be finite and `>= 0`.
    pub center_range: T,
    /// Seed of the generator that places the initial centers (xoshiro256++).
    /// Default `0`. Any value is valid; equal seeds give bit-identical networks.
    pub seed: u64,
    /// Largest `dt` a step accepts unchanged. Units: s. Default `0.05`.
    /// Must be finite and `> 0`.
    pub dt_max: T,
    /// What to do with `dt > dt_max`. Default [`DtPolicy::Clamp`].
    pub dt_policy: DtPolicy,
    /// Leak the online weights toward the prior network's (`W_prior = W_A` in step 12)
    /// instead of toward zero. Default `false` (the paper's e-modification). With a
    /// controller from [`Controller::new`](crate::Controller::new) the prior's weights are
    /// zero, so this only matters after [`Controller::from_prior`](crate::Controller::from_prior).
    pub leak_to_prior: bool,
    /// Parallel PD assist of the learning stage. Default `None` (off).
    pub pd: Option<PdAssist<T>>,
    /// Reset the online network to the prior when it diverges. Default `None` (off).
    pub divergence: Option<Divergence<T>>,
    /// Dormant neurons. Default `None` (every neuron always awake: the plain law).
    pub dormancy: Option<Dormancy<T>>,
}

impl<T: Real> Config<T> {
    /// The gains of the paper's simulation (section V.A): `Kd = [200, 200, 100]`,
    /// `lambda = 0.5`, `Gamma = diag(200, 200, 100)`, widths 1, random centers,
    /// with `zeta = 0.01`, `eps_N = 0.5`, `d_B = 5`, a 0.05 boundary layer and no weight bound
    /// (values the paper does not state). Use it with 25 neurons:
    /// [`PaperController`](crate::PaperController).
    pub fn paper() -> Self {
        let t = T::of;
        Self {
            kd: Vector3::new(t(200.0), t(200.0), t(100.0)),
            lam: Vector3::repeat(t(0.5)),
            gamma: Vector3::new(t(200.0), t(200.0), t(100.0)),
            zeta: t(0.01),
            eps_n: t(0.5),
            d_b: t(5.0),
            boundary_layer: t(0.05),
            w_max: t(f64::INFINITY),
            input_scale: SVector::repeat(T::one()),
            width: T::one(),
            center_range: T::one(),
            seed: 0,
            dt_max: t(0.05),
            dt_policy: DtPolicy::Clamp,
            leak_to_prior: false,
            pd: None,
            divergence: None,
            dormancy: None,
        }
    }

    /// The paper's gains with the improvements of section III.B switched on: leak toward
    /// the prior network, the parallel PD assist, the divergence monitor and dormant
    /// neurons, each with
    /// its defaults, and a thinner boundary layer of the robust term (`0.01` m/s instead of
    /// `0.05`: with the rest of the wrench learned, a stiffer robust term tracks better on
    /// every built-in scenario of omr-sim, docs/results.md, "Learning against the model").
    /// (The prior is the offline fit when the controller is built with
    /// [`Controller::from_prior`](crate::Controller::from_prior).)
    pub fn improved() -> Self {
        Self {
            boundary_layer: T::of(0.01),
            leak_to_prior: true,
            pd: Some(PdAssist::default()),
            divergence: Some(Divergence::default()),
            dormancy: Some(Dormancy::default()),
            ..Self::paper()
        }
    }

    /// Checks every field; the first invalid one is named in the error.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (field, v) in [("kd", &self.kd), ("lam", &self.lam), ("gamma", &self.gamma)] {
            for &x in v.iter() {
                nonneg(field, x)?;
            }
        }
        for (field, v) in [("kd", &self.kd), ("lam", &self.lam)] {
            gain(field, v)?;
        }
        nonneg("zeta", self.zeta)?;
        nonneg("eps_n", self.eps_n)?;
        nonneg("d_b", self.d_b)?;
        if !(self.eps_n + self.d_b).is_finite() {
            return Err(ConfigError::NotFinite { field: "d_b" });
        }
        nonneg("boundary_layer", self.boundary_layer)?;
        // +inf is allowed (no bound); NaN is neither above nor below zero.
        let is_nan = !(self.w_max <= T::zero() || self.w_max > T::zero());
        if is_nan {
            return Err(ConfigError::NotFinite { field: "w_max" });
        }
        if self.w_max <= T::zero() {
            return Err(ConfigError::NotPositive { field: "w_max" });
        }
        // Below this the sum of squares of weights near the bound underflows, and a norm
        // that reads 0 could never trigger step 13.
        if self.w_max < T::EPS {
            return Err(ConfigError::OutOfRange { field: "w_max" });
        }
        for &x in self.input_scale.iter() {
            nonneg("input_scale", x)?;
        }
        positive("width", self.width)?;
        crate::network::check_width(self.width).map_err(|_| ConfigError::OutOfRange { field: "width" })?;
        nonneg("center_range", self.center_range)?;
        positive("dt_max", self.dt_max)?;
        if let Some(pd) = &self.pd {
            for (field, v) in [("pd.kp", &pd.kp), ("pd.kv", &pd.kv)] {
                for &x in v.iter() {
                    nonneg(field, x)?;
                }
                gain(field, v)?;
            }
            positive("pd.fade", pd.fade)?;
        }
        if let Some(d) = &self.dormancy {
            let unit = |field, x: T| {
                nonneg(field, x)?;
                if x > T::one() { Err(ConfigError::OutOfRange { field }) } else { Ok(()) }
            };
            unit("dormancy.activation_threshold", d.activation_threshold)?;
            if d.activation_threshold >= T::one() {
                return Err(ConfigError::OutOfRange { field: "dormancy.activation_threshold" });
            }
            unit("dormancy.novelty_threshold", d.novelty_threshold)?;
            nonneg("dormancy.sleep_after", d.sleep_after)?;
            nonneg("dormancy.s_floor", d.s_floor)?;
            positive("dormancy.width_factor", d.width_factor)?;
            positive("dormancy.min_width", d.min_width)?;
            positive("dormancy.max_width", d.max_width)?;
            crate::network::check_width(d.min_width)
                .map_err(|_| ConfigError::OutOfRange { field: "dormancy.min_width" })?;
            crate::network::check_width(d.max_width)
                .map_err(|_| ConfigError::OutOfRange { field: "dormancy.max_width" })?;
            if d.max_width < d.min_width {
                return Err(ConfigError::AboveOther { field: "dormancy.min_width", other: "dormancy.max_width" });
            }
        }
        if let Some(d) = &self.divergence {
            positive("divergence.s_bound", d.s_bound)?;
            positive("divergence.window", d.window)?;
        }
        Ok(())
    }
}

impl<T: Real> Default for Config<T> {
    fn default() -> Self {
        Self::paper()
    }
}

fn nonneg<T: Real>(field: &'static str, x: T) -> Result<(), ConfigError> {
    if !x.is_finite() {
        Err(ConfigError::NotFinite { field })
    } else if x < T::zero() {
        Err(ConfigError::Negative { field })
    } else {
        Ok(())
    }
}

/// Largest feedback gain [`Config::validate`] accepts, per axis: `kd`, `lam` and the PD
/// assist's `kp`, `kv`. These multiply the tracking errors straight into the wrench
/// (`Kd s`, `Kd lambda e`, eq. 17, and `Kp e + Kv de`): with gains up to 1e9 (the paper's
/// are 0.5 to 200) the products stay finite for errors up to about 1e290 in f64 (1e20 in
/// f32), so a step refused for overflow can be blamed on an input that is too large. A
/// larger gain is a mistake (`kd = 1e300` made every ordinary step overflow), refused here,
/// naming the field. `gamma` has no such bound: a huge adaptation gain only holds the
/// update (the hold of step 12), it never makes the wrench overflow.
pub const GAIN_MAX: f64 = 1e9;

fn gain<T: Real>(field: &'static str, v: &Vector3<T>) -> Result<(), ConfigError> {
    if v.iter().any(|&x| x > T::of(GAIN_MAX)) { Err(ConfigError::TooLarge { field }) } else { Ok(()) }
}

fn positive<T: Real>(field: &'static str, x: T) -> Result<(), ConfigError> {
    nonneg(field, x)?;
    if x == T::zero() { Err(ConfigError::NotPositive { field }) } else { Ok(()) }
}

/// Why a [`Config`] was refused. Every variant names the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigError {
    /// The field is NaN or infinite (or, for `d_b`, `eps_n + d_b` overflows).
    NotFinite {
        /// The field's name in [`Config`].
        field: &'static str,
    },
    /// The field is negative.
    Negative {
        /// The field's name in [`Config`].
        field: &'static str,
    },
    /// The field must be strictly positive and is zero (or negative).
    NotPositive {
        /// The field's name in [`Config`].
        field: &'static str,
    },
    /// The field is finite and of the right sign but outside its range: a width whose
    /// `1 / (2 sigma^2)` overflows or underflows, a `w_max` below machine epsilon, a
    /// dormancy threshold above 1. The message says what is accepted.
    OutOfRange {
        /// The field's name in [`Config`].
        field: &'static str,
    },
    /// A gain above [`GAIN_MAX`] (`kd`, `lam`, `pd.kp`, `pd.kv`).
    TooLarge {
        /// The field's name in [`Config`].
        field: &'static str,
    },
    /// The field must not be above `other` (`dormancy.min_width` above
    /// `dormancy.max_width`).
    AboveOther {
        /// The field's name in [`Config`].
        field: &'static str,
        /// The field it must not exceed.
        other: &'static str,
    },
}

impl ConfigError {
    /// The name of the offending field.
    pub fn field(&self) -> &'static str {
        match *self {
            Self::NotFinite { field }
            | Self::Negative { field }
            | Self::NotPositive { field }
            | Self::OutOfRange { field }
            | Self::TooLarge { field }
            | Self::AboveOther { field, .. } => field,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite { field } => write!(f, "config field `{field}` must be finite"),
            Self::Negative { field } => write!(f, "config field `{field}` must not be negative"),
            Self::NotPositive { field } => write!(f, "config field `{field}` must be positive"),
            Self::OutOfRange { field } => write!(f, "config field `{field}` {}", accepted_range(field)),
            Self::TooLarge { field } => {
                write!(f, "config field `{field}` is above the largest accepted gain {GAIN_MAX:e} (per axis)")
            }
            Self::AboveOther { field, other } => write!(f, "config field `{field}` must be <= `{other}`"),
        }
    }
}

/// What [`ConfigError::OutOfRange`] accepts for `field`, for its message.
fn accepted_range(field: &str) -> &'static str {
    match field {
        "dormancy.activation_threshold" => "must be in [0, 1)",
        "dormancy.novelty_threshold" => "must be in [0, 1]",
        "w_max" => "must be at least the float type's machine epsilon (inf: no bound)",
        "width" | "dormancy.min_width" | "dormancy.max_width" => {
            "is too small or too large a width for the float type: 1 / (2 width^2) must be finite and positive \
             (about 5e-155 to 9e153 in f64, 4e-20 to 1e19 in f32)"
        }
        _ => "is out of the representable range",
    }
}

impl core::error::Error for ConfigError {}
