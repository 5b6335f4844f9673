//! Wheel-failure monitor: detects a wheel whose motor has stopped delivering torque when
//! nobody reports it, from what the robot measures.
//!
//! # Why the body, not the wheel
//!
//! A dead motor's wheel keeps rolling: the floor turns it, so its encoder reads the speed
//! the body's motion gives it and nothing at the wheel shows the failure. What shows is
//! the body: the wrench the commanded torques should give is not there. The monitor is a
//! discrete **momentum observer** on the nominal rigid-body model. With the body velocity
//! `v = [vx, vy, omega]` (body frame), the encoder speeds `w`, the allocation matrix `B`
//! (columns `b_k`, [`WheelLayout::matrix`]), wheel radius `r` and spin inertia `J`, the
//! generalized momentum `P = M v + B (J / r) w` (`M = diag(m, m, I)`, the robot without its
//! wheels' spin) obeys
//!
//! ```text
//! dP/dt = B t / r - C(v) v - F(v) + d,     C(v) v = [-m omega vy, m omega vx, 0]
//! ```
//!
//! with `t` the wheel torques, `F` the nominal losses (viscous `D v` and a rolling
//! resistance `c` per wheel along `b_k`, smoothed as `tanh(b_k . v / v_s)`) and `d`
//! everything else. Each period gives the raw residual
//! `(P - P_prev) / dt - (B t / r - C v - F)`, `residual` is its first-order low-pass
//! (time constant [`MonitorConfig::observer_time`]) and `baseline` a slow low-pass of that
//! ([`MonitorConfig::baseline_time`]) which absorbs what the nominal model gets wrong
//! slowly (mass, friction coefficients, a payload). The monitor decides on the difference
//! `delta = residual - baseline`.
//!
//! # The test, derived
//!
//! If wheel `k` is dead, the commanded rim force `f_k = t_k / r` is missing:
//! `delta = -b_k f_k + d'`, where `d'` is the disturbance. The least-squares fit of
//! `delta = -b_k phi` gives the missing rim force `phi_k = -(b_k . delta) / |b_k|^2` (N).
//! A disturbance within the box [`MonitorConfig::disturbance`] moves `phi_k` by at most
//! `D_k = sum_i |b_k,i| d_i / |b_k|^2`; the baseline, the mean of about
//! `n = baseline_time / disturbance_hold` independent draws, is itself off by up to
//! `3 / sqrt(3 n)` of the bound (its 3-sigma), so the bound used is `D_k (1 + 3 / sqrt(3 n))`
//! (1.55 `D_k` at the defaults). The model's parameters are trusted to
//! [`MonitorConfig::model_tolerance`]: the fast part of the wrench the model explains
//! (inertia, Coriolis, losses, less its own baseline) widens the bound by that fraction,
//! projected the same way. Wheel `k` is *suspect* in a period when
//!
//! 1. `phi_k sign(f_k) > max(|f_k| / 2, bound_k)`: more than half the commanded force is
//!    missing (the midpoint between the hypotheses "healthy", `phi = 0`, and "dead",
//!    `phi = f_k`: the likelihood-ratio threshold for a symmetric noise), and more than the
//!    disturbance and the model error could take away;
//! 2. `|phi_k sign(f_k) - |f_k|| <= bound_k`: about what the wheel was asked for (a
//!    deficit much larger than the command is not this wheel's);
//! 3. `|delta + b_k phi_k| <= |d| + ...` (the same widened bound): once wheel `k`'s loss is
//!    taken out, what is left is within the disturbance, so one wheel explains the deficit.
//!
//! Of the suspects, the one with the smallest leftover (3) is the candidate, and it is
//! judged only when
//!
//! 4. one torque limit shared by every motor (derated or sagging drives: each wheel loses
//!    what it was asked beyond the limit) does not explain `delta` as well;
//! 5. no commanded torque is at the layout's limit (a saturated drive);
//! 6. no wheel slips: every encoder speed is within [`MonitorConfig::slip_speed`] of the
//!    speed the measured body velocity gives it (`B^T v / r`). On a slippery floor the
//!    forces are traction-limited and the residual shows a deficit that is not a failure;
//! 7. no *shared anomaly* is in progress: a deficit beyond the bound whose direction no
//!    single wheel explains for three observer time constants (the time a dead wheel's
//!    step takes to reach 95 % in the observer) is the drive's as a whole (a new floor),
//!    and no wheel is judged until the deficit has been within the bound for a baseline
//!    time.
//!
//! A wheel whose evidence (time as the candidate, less time not, never below zero)
//! reaches [`MonitorConfig::persistence`] is declared failed and stays so (latched) until [`WheelMonitor::reset`] or [`WheelMonitor::clear`]. The caller
//! then moves the allocation to the other wheels ([`WheelLayout::with_available`]). The
//! baseline is frozen while a wheel is a candidate, and learns ten times slower while the
//! deficit is beyond the bound, so a developing failure is not absorbed into it; until one
//! baseline time has passed it is the running mean. A period without a usable measurement
//! ([`WheelMonitor::skip`], or non-finite values) restarts the observer; decisions resume
//! once it has settled (three observer time constants) and the baseline has seen one
//! baseline time of data.
//!
//! # The probe
//!
//! A passive test cannot be sure of a wheel asked for little: a dead wheel commanded 4-8 N
//! misses a force about the disturbance's reach (3 N per axis), and within 100 ms there
//! are only two independent disturbance draws. Four wheels have one spare direction: the
//! null space of `B`, rim forces `alpha u` with `B u = 0` that push the wheels against
//! each other and not the body. They do no work on it either (`u . B^T v = 0`: the
//! wheels' rim speeds are `B^T v`). [`WheelMonitor::probe`] adds such a pattern to the
//! allocation's torques, the smallest that commands every wheel at least
//! [`MonitorConfig::probe`] (2.5) times its bound. A dead wheel then misses more than
//! twice its bound: test 1 holds whatever the disturbance does, and a torque limit shared
//! by every motor cannot pass for it (every wheel carries a comparable force). The probe
//! keeps to one side of the null line while that side reaches the target, because a side
//! switch turns a dead wheel's missing force round while the observer follows it. It
//! rests while a wheel is failed or unavailable (three wheels have no spare direction),
//! and for a baseline time after a wheel slipped (no traction to spare) or after an
//! anomaly that is the drive's (7 above) or that no wheel was found for in the time a dead
//! wheel takes (derated motors clip the probe, and a clipped probe is felt).
//!
//! Measured on omr-sim's fault campaign (crates/omr-lab/examples/detector_study.rs,
//! `rbf` with the monitor): the dead wheel is found in 53-55 ms on each of 20 seeds, the
//! observer's settling plus [`MonitorConfig::persistence`]. Without the probe it took
//! 67-154 ms, and the 154 ms case was a torque limit shared by every motor passing for
//! the most loaded wheel's failure.
//!
//! Everything is fixed-size (`N` wheels, const generic), no allocation, no panic; `f32`
//! and `f64`.

use nalgebra::{Matrix3, SVector, Vector3};

use crate::Real;
use crate::controller::codec::{CRC32, PersistError, Writer};
use crate::wheels::WheelLayout;

/// The first four bytes of a saved monitor state.
pub const MONITOR_MAGIC: [u8; 4] = *b"OMRW";
/// The monitor state format this code writes and reads.
pub const MONITOR_VERSION: u16 = 2;
/// Header: magic, version (u16), scalar size (u8), reserved 0 (u8), wheel count (u32),
/// reserved 0 (u32).
const HEADER: usize = 16;
/// Scalars of the state besides the per-wheel ones: momentum, velocity, residual,
/// baseline, explained and its baseline (3 each), settled, baseline age, normal-for,
/// unexplained-for, probe-off, abnormal-for, probe side.
const FIXED_SCALARS: usize = 6 * 3 + 7;

/// What the monitor knows of the robot, and its thresholds. Plain data: build it with
/// [`MonitorConfig::new`] (the robot's mass and inertia, the rest at their defaults) and
/// set fields; [`WheelMonitor::new`] validates it once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitorConfig<T: Real> {
    /// Mass moving with the chassis, wheels included (not their spin), kg. No default
    /// (the argument of [`MonitorConfig::new`]). Must be finite and `> 0`.
    pub mass: T,
    /// Yaw inertia about the chassis origin, wheels' spin excluded, kg m^2. No default.
    /// Must be finite and `> 0`.
    pub inertia: T,
    /// One wheel's spin inertia `J`, kg m^2. Default `0` (not modelled). Must be finite
    /// and `>= 0`.
    pub wheel_inertia: T,
    /// Viscous loss matrix `D` (body frame): the wrench `D v` the drive supplies against
    /// viscous losses, N s/m and N m s/rad. Default zero. Must be finite.
    pub viscous: Matrix3<T>,
    /// Rolling resistance per wheel, as a rim force along the wheel's drive direction
    /// against its rolling, N. Default `0`. Must be finite and `>= 0`.
    pub rolling_resistance: T,
    /// Rim speed over which the rolling resistance changes sign (`tanh(b_k . v / v_s)`),
    /// m/s. Default `0.01`. Must be finite and `> 0`.
    pub rolling_speed: T,
    /// Bound on the unmodelled wrench's fast part, per axis (a box): N, N, N m.
    /// Default `[3, 3, 2]` (the paper's fig. 4). Must be finite and `>= 0`.
    pub disturbance: Vector3<T>,
    /// How long the disturbance holds one value before it changes to an independent one,
    /// s: its correlation time, which sets how well the baseline averages it out (see the
    /// module docs). Default `0.05` (the paper's fig. 4). Must be finite and `> 0`.
    pub disturbance_hold: T,
    /// Time constant of the observer's low-pass, s. Default `0.005` (a dead wheel's step
    /// reaches 95 % in 15 ms). Must be finite and `> 0`.
    pub observer_time: T,
    /// Time constant of the baseline, s. Default `0.5`. Must be finite and above
    /// `observer_time`.
    pub baseline_time: T,
    /// Relative uncertainty of the model's parameters (mass, inertia, loss coefficients):
    /// the wrench the model explains is trusted to this fraction. Unitless, default `0.3`.
    /// Must be finite and `>= 0`.
    pub model_tolerance: T,
    /// Evidence a wheel needs to be declared failed: the time it has been the candidate,
    /// less the time it has not (an up-down counter), s. Default `0.05`, one
    /// [`disturbance_hold`](Self::disturbance_hold): a disturbance draw that happens to look
    /// like a dead wheel cannot by itself keep a wheel the candidate for long enough (the
    /// fault campaign's derated motors raised false alarms at 0.02 and 0.04 s). Must be
    /// finite and `>= 0`.
    pub persistence: T,
    /// Largest difference between a wheel's encoder speed and the speed the body's
    /// velocity gives it before the wheel counts as slipping, rad/s. Default `0.5`.
    /// Must be finite and `> 0`.
    pub slip_speed: T,
    /// Strength of the null-space probe ([`WheelMonitor::probe`]): while every wheel
    /// works, a pattern of rim forces the body does not feel is added so that every wheel
    /// is commanded at least `probe` times its disturbance bound. Unitless, default `2.5`:
    /// a dead wheel's missing force then exceeds half its command and the bound whatever
    /// the disturbance does (that needs more than 2; see the module docs). `0` turns the
    /// probe off. Must be finite and `>= 0`.
    pub probe: T,
}

impl<T: Real> MonitorConfig<T> {
    /// The robot's `mass` (kg) and yaw `inertia` (kg m^2), every other field at its
    /// default.
    pub fn new(mass: T, inertia: T) -> Self {
        Self {
            mass,
            inertia,
            wheel_inertia: T::zero(),
            viscous: Matrix3::zeros(),
            rolling_resistance: T::zero(),
            rolling_speed: T::of(0.01),
            disturbance: Vector3::new(T::of(3.0), T::of(3.0), T::of(2.0)),
            disturbance_hold: T::of(0.05),
            observer_time: T::of(0.005),
            baseline_time: T::of(0.5),
            model_tolerance: T::of(0.3),
            persistence: T::of(0.05),
            slip_speed: T::of(0.5),
            probe: T::of(2.5),
        }
    }

    /// Checks every field; the first invalid one is named in the error.
    pub fn validate(&self) -> Result<(), MonitorError> {
        positive("mass", self.mass)?;
        positive("inertia", self.inertia)?;
        nonneg("wheel_inertia", self.wheel_inertia)?;
        if !self.viscous.iter().all(|x| x.is_finite()) {
            return Err(MonitorError::NotFinite { field: "viscous" });
        }
        nonneg("rolling_resistance", self.rolling_resistance)?;
        positive("rolling_speed", self.rolling_speed)?;
        for &x in self.disturbance.iter() {
            nonneg("disturbance", x)?;
        }
        positive("disturbance_hold", self.disturbance_hold)?;
        positive("observer_time", self.observer_time)?;
        positive("baseline_time", self.baseline_time)?;
        if self.baseline_time <= self.observer_time {
            return Err(MonitorError::OutOfRange { field: "baseline_time" });
        }
        nonneg("model_tolerance", self.model_tolerance)?;
        nonneg("persistence", self.persistence)?;
        positive("slip_speed", self.slip_speed)?;
        nonneg("probe", self.probe)?;
        Ok(())
    }
}

/// Why a [`MonitorConfig`] or a layout was refused. Every variant names the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum MonitorError {
    /// The field is NaN or infinite.
    NotFinite {
        /// The field's name in [`MonitorConfig`].
        field: &'static str,
    },
    /// The field is negative.
    Negative {
        /// The field's name in [`MonitorConfig`].
        field: &'static str,
    },
    /// The field must be strictly positive.
    NotPositive {
        /// The field's name in [`MonitorConfig`].
        field: &'static str,
    },
    /// The field is outside its range (`baseline_time` not above `observer_time`).
    OutOfRange {
        /// The field's name in [`MonitorConfig`].
        field: &'static str,
    },
}

impl MonitorError {
    /// The field the error is about.
    pub fn field(&self) -> &'static str {
        match *self {
            Self::NotFinite { field }
            | Self::Negative { field }
            | Self::NotPositive { field }
            | Self::OutOfRange { field } => field,
        }
    }
}

impl core::fmt::Display for MonitorError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NotFinite { field } => write!(f, "monitor field `{field}` is not finite"),
            Self::Negative { field } => write!(f, "monitor field `{field}` is negative"),
            Self::NotPositive { field } => write!(f, "monitor field `{field}` must be > 0"),
            Self::OutOfRange { field } => {
                write!(f, "monitor field `{field}` is out of range (baseline_time must exceed observer_time)")
            }
        }
    }
}

impl core::error::Error for MonitorError {}

fn nonneg<T: Real>(field: &'static str, x: T) -> Result<(), MonitorError> {
    if !x.is_finite() {
        Err(MonitorError::NotFinite { field })
    } else if x < T::zero() {
        Err(MonitorError::Negative { field })
    } else {
        Ok(())
    }
}

fn positive<T: Real>(field: &'static str, x: T) -> Result<(), MonitorError> {
    nonneg(field, x)?;
    if x > T::zero() { Ok(()) } else { Err(MonitorError::NotPositive { field }) }
}

/// What one [`WheelMonitor::update`] saw and decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict<T: Real, const N: usize> {
    /// Wheels declared failed (latched), this period included.
    pub failed: [bool; N],
    /// The wheel declared failed in this period, if one was.
    pub newly_failed: Option<usize>,
    /// Wheels suspect in this period (see the module docs).
    pub suspect: [bool; N],
    /// Missing rim force fitted per wheel, `phi_k`, N (positive: less than commanded along
    /// the commanded direction, for a positive `f_k`).
    pub deficit: [T; N],
    /// The commanded rim forces `f_k = t_k / r` of the period, N.
    pub commanded: [T; N],
    /// `delta = residual - baseline`, the unexplained wrench the test looks at: N, N, N m.
    pub delta: Vector3<T>,
    /// Some wheel slipped: decisions were held.
    pub slipping: bool,
    /// Some commanded torque was at the layout's limit: decisions were held.
    pub saturated: bool,
    /// An anomaly shared by the drive is in progress (see the module docs): decisions
    /// were held.
    pub shared: bool,
    /// The observer is (re)starting or settling: no decision was made.
    pub settling: bool,
}

/// The monitor's state, apart from its configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
struct State<T: Real, const N: usize> {
    /// Momentum of the previous measurement, and whether there was one.
    momentum: Vector3<T>,
    /// Body velocity of the previous measurement.
    velocity: Vector3<T>,
    primed: bool,
    /// Low-passed residual and its baseline, N, N, N m.
    residual: Vector3<T>,
    baseline: Vector3<T>,
    /// Low-passed wrench the model explains (inertia, Coriolis, losses) and its baseline.
    explained: Vector3<T>,
    explained_base: Vector3<T>,
    /// Time since the observer (re)started, and since the baseline started, s.
    settled: T,
    baseline_age: T,
    /// Time each wheel has been suspect in a row, s.
    pending: [T; N],
    /// How long the deficit has been within the normal bound, s; whether the current
    /// anomaly is one no single wheel explained when it started.
    normal_for: T,
    unexplained_for: T,
    shared_anomaly: bool,
    failed: [bool; N],
    /// How much longer the probe stays off after a wheel slipped or an anomaly no wheel was
    /// found for, s; how long the deficit has been beyond the normal bound, s.
    probe_off: T,
    abnormal_for: T,
    /// The null-space part of the last forces sent, `u . f / |u|^2` (N): the side of the
    /// probe the next one keeps to.
    probe_side: T,
}

impl<T: Real, const N: usize> State<T, N> {
    fn new() -> Self {
        let z = Vector3::zeros();
        Self {
            momentum: z,
            velocity: z,
            primed: false,
            residual: z,
            baseline: z,
            explained: z,
            explained_base: z,
            settled: T::zero(),
            baseline_age: T::zero(),
            pending: [T::zero(); N],
            normal_for: T::zero(),
            unexplained_for: T::zero(),
            shared_anomaly: false,
            failed: [false; N],
            probe_off: T::zero(),
            abnormal_for: T::zero(),
            probe_side: T::zero(),
        }
    }
}

/// The wheel-failure monitor for `N` wheels (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelMonitor<T: Real, const N: usize> {
    config: MonitorConfig<T>,
    /// `B` of the layout (all wheels), its radius.
    b: nalgebra::SMatrix<T, 3, N>,
    radius: T,
    /// The layout's torque limit: a commanded torque at it means a saturated drive.
    torque_max: T,
    /// Per wheel: `|b_k|^2`, and the disturbance bound on `phi_k`, N.
    b_norm2: [T; N],
    bound: [T; N],
    /// `|d|` of the disturbance box, for the leftover test.
    d_norm: T,
    /// The probe's direction: a null vector of `B` (`B u = 0`), largest entry 1 in
    /// magnitude; zero when `B` has none (three wheels). Per wheel, one over the rim force
    /// the probe aims for, `probe * bound_k` (1/N; 0 for no target).
    null: SVector<T, N>,
    probe_inv: [T; N],
    state: State<T, N>,
}

impl<T: Real, const N: usize> WheelMonitor<T, N> {
    /// A monitor for the wheels of `layout` (all of them, whatever its
    /// [`available`](WheelLayout::available) says) with `config`, validated here.
    pub fn new(config: MonitorConfig<T>, layout: &WheelLayout<T, N>) -> Result<Self, MonitorError> {
        config.validate()?;
        let b = *layout.matrix();
        let mut b_norm2 = [T::zero(); N];
        let mut bound = [T::zero(); N];
        for (k, col) in b.column_iter().enumerate() {
            let n2 = col.norm_squared();
            let reach = col.iter().zip(config.disturbance.iter()).fold(T::zero(), |s, (bi, di)| s + bi.abs() * *di);
            if let (Some(n), Some(d)) = (b_norm2.get_mut(k), bound.get_mut(k)) {
                *n = n2;
                // A layout's columns have a unit drive vector: |b_k| >= 1.
                *d = if n2 > T::zero() { reach / n2 } else { T::zero() };
            }
        }
        // The baseline holds the mean of about `n = baseline_time / disturbance_hold`
        // independent draws, uniform within the bound: its standard deviation is
        // `D / sqrt(3 n)`, and `delta = d - baseline` stays within `D (1 + 3 / sqrt(3 n))`
        // but for the baseline's 3-sigma tail.
        let n = (config.baseline_time / config.disturbance_hold).max(T::one());
        let margin = T::one() + T::of(3.0) / (T::of(3.0) * n).sqrt();
        for d in bound.iter_mut() {
            *d *= margin;
        }
        let d_norm = config.disturbance.norm() * margin;
        let torque_max = layout.torque_max();
        let null = null_vector(&b);
        let probe_inv = bound.map(|d| {
            let m = d * config.probe;
            if m > T::zero() { T::one() / m } else { T::zero() }
        });
        Ok(Self {
            config,
            b,
            radius: layout.radius(),
            torque_max,
            b_norm2,
            bound,
            d_norm,
            null,
            probe_inv,
            state: State::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MonitorConfig<T> {
        &self.config
    }

    /// Wheels declared failed.
    pub fn failed(&self) -> [bool; N] {
        self.state.failed
    }

    /// Back to the state of [`WheelMonitor::new`]: no wheel failed, observer restarting.
    pub fn reset(&mut self) {
        self.state = State::new();
    }

    /// Withdraws the verdict on `wheel` (repaired); out-of-range indices are ignored.
    pub fn clear(&mut self, wheel: usize) {
        if let (Some(f), Some(p)) = (self.state.failed.get_mut(wheel), self.state.pending.get_mut(wheel)) {
            *f = false;
            *p = T::zero();
        }
    }

    /// A period without a usable measurement: the observer restarts at the next update.
    pub fn skip(&mut self) {
        self.state.primed = false;
        self.state.settled = T::zero();
        self.state.pending = [T::zero(); N];
    }

    /// The wheel torques to send for the allocation's `torques` (N m, allocated with
    /// `layout`): `torques` plus the probe, a rim-force pattern `alpha u` in the null
    /// space of `B` (`B u = 0`: the body does not feel it, and it does no work on the body,
    /// `u . (B^T v) = 0`), with `alpha` the smallest that commands every wheel at least
    /// [`MonitorConfig::probe`] times its disturbance bound, or the one that comes closest,
    /// and every wheel within 90 % of the torque limit. A dead wheel's missing force is
    /// then unmistakable within one observer time constant, where a wheel asked for little
    /// would hide in the disturbance. Pass the result to the motors and to the next
    /// [`update`](Self::update).
    ///
    /// `torques` come back unchanged when the probe is off (`probe = 0`), when `B` has no
    /// null space (three wheels), while a wheel is failed or unavailable in `layout` (the
    /// allocation then has no spare direction), for a baseline time after a wheel slipped
    /// and after an anomaly shared by the drive or one no wheel was found for within
    /// `persistence` plus three observer time constants (derated motors would clip the
    /// probe, and a clipped probe is felt), when a torque is not finite or already beyond
    /// 90 % of the limit.
    pub fn probe(&self, layout: &WheelLayout<T, N>, torques: &SVector<T, N>) -> SVector<T, N> {
        let s = &self.state;
        let r = self.radius;
        let fmax = layout.torque_max() * T::of(0.9) / r;
        let forces = torques / r;
        let off = self.config.probe <= T::zero()
            || s.probe_off > T::zero()
            || s.failed.iter().any(|f| *f)
            || layout.available().iter().any(|a| !*a)
            || self.null.iter().all(|u| *u == T::zero())
            || !forces.iter().all(|f| f.is_finite() && f.abs() <= fmax);
        if off {
            return *torques;
        }
        let u = &self.null;
        // `alpha` keeping every wheel within the limit: 0 is inside.
        let (mut lo, mut hi) = (-T::of(f64::INFINITY), T::of(f64::INFINITY));
        for (f, uk) in forces.iter().zip(u.iter()) {
            if *uk != T::zero() {
                let (a, b) = ((-fmax - *f) / *uk, (fmax - *f) / *uk);
                lo = lo.max(a.min(b));
                hi = hi.min(a.max(b));
            }
        }
        // Per wheel with a target, its force and the probe's direction over the target: the
        // wheel's ratio to its target is `|a_k + alpha c_k|`.
        let mut a = [T::zero(); N];
        let mut c = [T::zero(); N];
        let mut n = 0;
        for ((f, uk), inv) in forces.iter().zip(u.iter()).zip(self.probe_inv.iter()) {
            if *inv > T::zero() {
                if let (Some(ak), Some(ck)) = (a.get_mut(n), c.get_mut(n)) {
                    *ak = *f * *inv;
                    *ck = *uk * *inv;
                    n += 1;
                }
            }
        }
        let (a, c) = (a.get(..n).unwrap_or(&[]), c.get(..n).unwrap_or(&[]));
        // The worst wheel's ratio with the probe `alpha`.
        let ratio = |alpha: T| {
            a.iter().zip(c.iter()).fold(T::of(f64::INFINITY), |g, (ak, ck)| g.min((*ak + alpha * *ck).abs()))
        };
        // Candidates: no probe; where a wheel reaches its target and the limits (the ends of
        // the set where every wheel does); if none reaches, where two wheels' ratios cross
        // (where the worst ratio peaks). The probe keeps
        // to the side of the last one sent while that side reaches the target: switching
        // sides turns a dead wheel's missing force round while the observer follows it.
        let side = s.probe_side;
        let mut reach: Option<T> = None;
        let mut reach_side: Option<T> = None;
        let mut peak = (ratio(T::zero()), T::zero());
        // Whether `alpha` (within the limits) brings every wheel to its target.
        let mut consider = |alpha: T| -> bool {
            if !alpha.is_finite() {
                return false;
            }
            let alpha = alpha.max(lo).min(hi);
            let g = ratio(alpha);
            let reaches = g >= T::one() - T::of(1e-6);
            if reaches {
                if reach.is_none_or(|r| alpha.abs() < r.abs()) {
                    reach = Some(alpha);
                }
                if alpha * side >= T::zero() && reach_side.is_none_or(|r| alpha.abs() < r.abs()) {
                    reach_side = Some(alpha);
                }
            }
            if g > peak.0 || (g == peak.0 && alpha.abs() < peak.1.abs()) {
                peak = (g, alpha);
            }
            reaches
        };
        // The set where every wheel reaches its target ends at reach points and the limits:
        // the smallest `alpha` in it (on either side) is one of these.
        let mut reached = consider(T::zero()) | consider(lo) | consider(hi);
        for (ai, ci) in a.iter().zip(c.iter()) {
            if *ci != T::zero() {
                let inv = T::one() / *ci;
                reached |= consider((T::one() - *ai) * inv);
                reached |= consider((-T::one() - *ai) * inv);
            }
        }
        // Out of reach within the limits: the best the limits allow, where two wheels'
        // ratios cross.
        if !reached {
            for (i, (ai, ci)) in a.iter().zip(c.iter()).enumerate() {
                for (aj, cj) in a.iter().zip(c.iter()).skip(i + 1) {
                    // a_i + alpha c_i = +-(a_j + alpha c_j)
                    for (num, den) in [(*aj - *ai, *ci - *cj), (-*aj - *ai, *ci + *cj)] {
                        if den != T::zero() {
                            consider(num / den);
                        }
                    }
                }
            }
        }
        let alpha = reach_side.or(reach).unwrap_or(peak.1);
        let limit = layout.torque_max();
        (forces + u * alpha).map(|f| (f * r).max(-limit).min(limit))
    }

    /// One period of `dt` seconds that ended with the measured body velocity `v` (body
    /// frame: m/s, m/s, rad/s) and encoder speeds `w` (rad/s), during which the wheels were
    /// commanded the torques `torques` (N m, the allocation the caller sent). Non-finite
    /// inputs count as [`WheelMonitor::skip`]; a non-finite `dt` or `dt <= 0` (a second
    /// call at the same instant) changes nothing.
    pub fn update(&mut self, v: &Vector3<T>, w: &SVector<T, N>, torques: &SVector<T, N>, dt: T) -> Verdict<T, N> {
        let mut out = Verdict {
            failed: self.state.failed,
            newly_failed: None,
            suspect: [false; N],
            deficit: [T::zero(); N],
            commanded: [T::zero(); N],
            delta: Vector3::zeros(),
            slipping: false,
            saturated: false,
            shared: false,
            settling: true,
        };
        if !(dt.is_finite() && dt > T::zero()) {
            return out;
        }
        let finite = v.iter().chain(w.iter()).chain(torques.iter()).all(|x| x.is_finite());
        if !finite {
            self.skip();
            return out;
        }
        let c = &self.config;
        let j_r = c.wheel_inertia / self.radius;
        let p = Vector3::new(c.mass * v[0], c.mass * v[1], c.inertia * v[2]) + self.b * w * j_r;
        let forces = torques / self.radius;
        for (o, f) in out.commanded.iter_mut().zip(forces.iter()) {
            *o = *f;
        }
        let s = &mut self.state;
        let u2 = self.null.norm_squared();
        s.probe_side = if u2 > T::zero() { self.null.dot(&forces) / u2 } else { T::zero() };
        if !s.primed {
            s.momentum = p;
            s.velocity = *v;
            s.primed = true;
            s.settled = T::zero();
            return out;
        }
        // The model over the period, at its mean velocity.
        let vm = (s.velocity + v) * T::of(0.5);
        let coriolis = Vector3::new(-c.mass * vm[2] * vm[1], c.mass * vm[2] * vm[0], T::zero());
        let mut losses = c.viscous * vm;
        if c.rolling_resistance > T::zero() {
            for col in self.b.column_iter() {
                let x = col.dot(&vm) / c.rolling_speed;
                losses += col * (c.rolling_resistance * tanh(x));
            }
        }
        // What the model explains (inertia, Coriolis, losses) and what is left of it.
        let explained = (p - s.momentum) / dt + coriolis + losses;
        // A wheel declared failed delivers nothing, whatever it is still commanded: its
        // missing force is explained, not left for another wheel to be blamed for.
        let mut delivered = forces;
        for (d, dead) in delivered.iter_mut().zip(s.failed.iter()) {
            if *dead {
                *d = T::zero();
            }
        }
        let raw = explained - self.b * delivered;
        s.momentum = p;
        s.velocity = *v;
        if !raw.iter().all(|x| x.is_finite()) {
            self.skip();
            return out;
        }
        let a = (dt / c.observer_time).min(T::one());
        s.residual += (raw - s.residual) * a;
        s.explained += (explained - s.explained) * a;
        s.settled += dt;
        let delta = s.residual - s.baseline;
        out.delta = delta;
        // The model's parameters are known within `model_tolerance`: the fast part of the
        // wrench it explains (what the baseline has not seen) is uncertain by that much.
        let fast = (s.explained - s.explained_base).abs() * c.model_tolerance;
        let d_now = self.d_norm + fast.norm();

        // Slip: encoder against the speed the body velocity gives the wheel.
        let kin = self.b.transpose() * v / self.radius;
        out.slipping = w.iter().zip(kin.iter()).any(|(wi, ki)| (*wi - *ki).abs() > c.slip_speed);

        let ready = s.settled >= T::of(3.0) * c.observer_time && s.baseline_age >= c.baseline_time;
        out.settling = !ready;
        // The suspect that explains the deficit best (smallest leftover).
        let mut best: Option<(usize, T)> = None;
        // The smallest leftover of any wheel, suspect or not: whether one wheel's direction
        // explains the deficit at all.
        let mut shape = delta.norm();
        for k in 0..N {
            let (Some(&n2), Some(&bound), Some(&f)) = (self.b_norm2.get(k), self.bound.get(k), forces.get(k)) else {
                continue;
            };
            if n2 <= T::zero() {
                continue;
            }
            let col = self.b.column(k);
            let phi = -col.dot(&delta) / n2;
            if let Some(d) = out.deficit.get_mut(k) {
                *d = phi;
            }
            let reach = col.iter().zip(fast.iter()).fold(T::zero(), |acc, (bi, u)| acc + bi.abs() * *u) / n2;
            let bound = bound + reach;
            let lost = if f < T::zero() { -phi } else { phi };
            let left = (delta + col * phi).norm();
            if s.failed.get(k).copied().unwrap_or(true) {
                continue;
            }
            shape = shape.min(left);
            let fa = f.abs();
            let pass = lost > (fa * T::of(0.5)).max(bound) && (lost - fa).abs() <= bound && left <= d_now;
            if pass {
                if let Some(x) = out.suspect.get_mut(k) {
                    *x = true;
                }
                if best.is_none_or(|(_, l)| left < l) {
                    best = Some((k, left));
                }
            }
        }
        // A saturated drive: the deficit may be the limit's (or a derated motor's), not a
        // failure.
        let limit = self.torque_max * (T::one() - T::of(1e-6));
        out.saturated = torques.iter().any(|t| t.abs() >= limit);
        // A torque limit shared by every motor (derated or sagging drives) takes from each
        // wheel what it was asked beyond the limit: if that explains the deficit as well as
        // one dead wheel does, no wheel is singled out.
        let shared = shared_limit_leftover(&self.b, &delivered, &delta);
        let best = best.filter(|(_, left)| *left < shared);
        // An anomaly (a deficit beyond what disturbance and model error explain) that no
        // single wheel explains when it starts is shared by the drive (derated motors, a new
        // floor): no wheel is judged until the deficit has been normal for a baseline time.
        let normal = delta.norm() <= d_now;
        if normal {
            s.unexplained_for = T::zero();
            s.normal_for += dt;
            if s.normal_for >= c.baseline_time {
                s.shared_anomaly = false;
            }
        } else {
            // A dead wheel's deficit reaches its signature within three observer time
            // constants (95 % of the step); one that no wheel explains after that is not
            // one wheel's.
            if shape > d_now {
                s.unexplained_for += dt;
                if s.unexplained_for >= T::of(3.0) * c.observer_time {
                    s.shared_anomaly = true;
                }
            } else {
                s.unexplained_for = T::zero();
            }
            s.normal_for = T::zero();
        }
        out.shared = s.shared_anomaly;
        // The probe rests for a baseline time from any period in which it cannot help or
        // would hurt: a slipping wheel has no traction to spare for it; a shared anomaly,
        // or a deficit whose direction is no single wheel's (what one starts as), is the
        // drive's, and derated motors clip the probe at once (every period of a clipped
        // probe is drive the body loses); a deficit beyond the bound that no wheel was
        // declared for in the time a dead wheel takes (its step through the observer, then
        // the persistence) is not one it can settle.
        s.abnormal_for = if normal { T::zero() } else { s.abnormal_for + dt };
        let rest = out.slipping
            || s.shared_anomaly
            || (!normal && shape > d_now)
            || s.abnormal_for >= c.persistence + T::of(3.0) * c.observer_time;
        s.probe_off = if rest { c.baseline_time } else { (s.probe_off - dt).max(T::zero()) };
        let judge = ready && !out.slipping && !out.saturated && !s.shared_anomaly;
        let chosen = if judge { best.map(|(k, _)| k) } else { None };
        // Evidence per wheel: up while it is the candidate, down as fast otherwise (an
        // up-down counter: one period that misses does not throw away the rest), and gone
        // for every wheel while judging is held.
        for (k, p) in s.pending.iter_mut().enumerate() {
            if chosen == Some(k) {
                *p += dt;
                if *p >= c.persistence {
                    if let Some(fl) = s.failed.get_mut(k) {
                        *fl = true;
                        out.newly_failed = Some(k);
                    }
                    *p = T::zero();
                }
            } else if judge {
                *p = (*p - dt).max(T::zero());
            } else {
                *p = T::zero();
            }
        }
        out.failed = s.failed;
        // The baseline learns what is normal: frozen while a wheel is pending, and slowed
        // tenfold while the deficit is beyond what disturbance and model error explain (a
        // loss shared by every wheel, a new payload), so a lasting change is absorbed in
        // seconds but an anomaly is not learnt in the time it takes to judge it. Until one
        // baseline time has passed it is the running mean (no start-up bias).
        if s.pending.iter().all(|p| *p <= T::zero()) {
            s.baseline_age += dt;
            let tb = if normal { c.baseline_time } else { c.baseline_time * T::of(10.0) };
            let b = (dt / tb.min(s.baseline_age)).min(T::one());
            s.baseline += (s.residual - s.baseline) * b;
            s.explained_base += (s.explained - s.explained_base) * b;
        }
        out
    }
}

impl<T: Real, const N: usize> WheelMonitor<T, N> {
    /// Bytes of a saved state: the header, `25 + N` scalars, `N + 2` flag bytes and a
    /// CRC-32.
    pub const STATE_BYTES: usize = HEADER + (FIXED_SCALARS + N) * T::BYTES + N + 2 + 4;

    /// Writes the monitor's state (not its configuration) to `buf[..STATE_BYTES]` and
    /// returns `STATE_BYTES`. Little-endian: the header (magic `b"OMRW"`, version,
    /// scalar size, wheel count), the scalars (momentum, velocity, residual, baseline, the
    /// explained wrench and its baseline, 3 each; the settled time, the baseline's age, the
    /// normal and unexplained times, the probe's off time, the abnormal time; the per-wheel
    /// pending times; the probe's side), the flags (primed, failed per wheel, shared anomaly, one
    /// byte each, 0 or 1) and the CRC-32 of everything before it. Saved beside the
    /// controller's state ([`Controller::save`](crate::Controller::save)), it resumes the
    /// monitor exactly, a wheel found failed included.
    pub fn save(&self, buf: &mut [u8]) -> Result<usize, PersistError> {
        let Some(buf) = buf.get_mut(..Self::STATE_BYTES) else {
            return Err(PersistError::BufferTooSmall { needed: Self::STATE_BYTES });
        };
        let s = &self.state;
        let mut w = Writer::new(buf);
        w.bytes(&MONITOR_MAGIC);
        w.bytes(&MONITOR_VERSION.to_le_bytes());
        w.bytes(&[T::BYTES as u8, 0]);
        w.u32(u32::try_from(N).unwrap_or(u32::MAX));
        w.u32(0);
        for v in [s.momentum, s.velocity, s.residual, s.baseline, s.explained, s.explained_base] {
            w.scalars(v.as_slice());
        }
        w.scalars(&[s.settled, s.baseline_age, s.normal_for, s.unexplained_for, s.probe_off, s.abnormal_for]);
        w.scalars(&s.pending);
        w.scalars(&[s.probe_side]);
        w.bytes(&[u8::from(s.primed)]);
        for f in s.failed {
            w.bytes(&[u8::from(f)]);
        }
        w.bytes(&[u8::from(s.shared_anomaly)]);
        Ok(w.finish())
    }

    /// Replaces the state with one [`save`](Self::save) wrote for `N` wheels and the same
    /// scalar type. Refused, with the monitor unchanged, for a buffer that is not exactly
    /// such a state: magic, version, scalar size, reserved bytes, wheel count, length, CRC,
    /// a non-finite scalar, a negative time, a flag other than 0 or 1.
    pub fn load(&mut self, buf: &[u8]) -> Result<(), PersistError> {
        let n = Self::STATE_BYTES;
        if !buf.iter().zip(MONITOR_MAGIC.iter()).all(|(a, b)| a == b) || buf.len() < 4 {
            return Err(PersistError::BadMagic);
        }
        if buf.len() < HEADER {
            return Err(PersistError::Truncated { found: buf.len(), expected: n });
        }
        let u16_at = |i: usize| u16::from_le_bytes([byte(buf, i), byte(buf, i + 1)]);
        let u32_at =
            |i: usize| u32::from_le_bytes([byte(buf, i), byte(buf, i + 1), byte(buf, i + 2), byte(buf, i + 3)]);
        let version = u16_at(4);
        if version != MONITOR_VERSION {
            return Err(PersistError::UnsupportedVersion { found: version });
        }
        let tag = byte(buf, 6);
        if usize::from(tag) != T::BYTES {
            return Err(PersistError::ScalarMismatch { found: tag, expected: T::BYTES as u8 });
        }
        if byte(buf, 7) != 0 {
            return Err(PersistError::BadReserved { found: byte(buf, 7) });
        }
        if u32_at(12) != 0 {
            // The four reserved bytes: report the first non-zero one.
            let found = (12..16).map(|i| byte(buf, i)).find(|b| *b != 0).unwrap_or(0);
            return Err(PersistError::BadReserved { found });
        }
        let wheels = u64::from(u32_at(8));
        if wheels != N as u64 {
            return Err(PersistError::SizeMismatch { what: "wheels", found: wheels, expected: N as u64 });
        }
        if buf.len() < n {
            return Err(PersistError::Truncated { found: buf.len(), expected: n });
        }
        if buf.len() > n {
            return Err(PersistError::TrailingBytes { found: buf.len(), expected: n });
        }
        let body = buf.get(..n - 4).unwrap_or(&[]);
        let stored = u32_at(n - 4);
        let computed = CRC32.checksum(body);
        if stored != computed {
            return Err(PersistError::BadCrc { stored, computed });
        }
        // Decode into a copy; commit only if every field is valid.
        let mut st = self.state;
        let mut at = HEADER;
        let mut scalar = |what: &'static str| -> Result<T, PersistError> {
            let x = body
                .get(at..at + T::BYTES)
                .and_then(T::read_le)
                .ok_or(PersistError::Truncated { found: buf.len(), expected: n })?;
            at += T::BYTES;
            if x.is_finite() { Ok(x) } else { Err(PersistError::NotFinite { what }) }
        };
        let mut vec3 = |what| -> Result<Vector3<T>, PersistError> {
            Ok(Vector3::new(scalar(what)?, scalar(what)?, scalar(what)?))
        };
        st.momentum = vec3("momentum")?;
        st.velocity = vec3("velocity")?;
        st.residual = vec3("residual")?;
        st.baseline = vec3("baseline")?;
        st.explained = vec3("explained")?;
        st.explained_base = vec3("explained_base")?;
        let mut time = |what: &'static str| -> Result<T, PersistError> {
            let x = scalar(what)?;
            if x < T::zero() { Err(PersistError::Negative { what }) } else { Ok(x) }
        };
        st.settled = time("settled")?;
        st.baseline_age = time("baseline_age")?;
        st.normal_for = time("normal_for")?;
        st.unexplained_for = time("unexplained_for")?;
        st.probe_off = time("probe_off")?;
        st.abnormal_for = time("abnormal_for")?;
        for p in st.pending.iter_mut() {
            *p = time("pending")?;
        }
        st.probe_side = scalar("probe_side")?;
        let flag = |what: &'static str, index: usize, b: u8| -> Result<bool, PersistError> {
            match b {
                0 => Ok(false),
                1 => Ok(true),
                found => Err(PersistError::BadFlag { what, index, found }),
            }
        };
        let flags = body.get(at..).unwrap_or(&[]);
        st.primed = flag("primed", 0, flags.first().copied().unwrap_or(2))?;
        for (i, f) in st.failed.iter_mut().enumerate() {
            *f = flag("failed", i, flags.get(1 + i).copied().unwrap_or(2))?;
        }
        st.shared_anomaly = flag("shared_anomaly", 0, flags.get(1 + N).copied().unwrap_or(2))?;
        self.state = st;
        Ok(())
    }
}

fn byte(buf: &[u8], i: usize) -> u8 {
    buf.get(i).copied().unwrap_or(0)
}

/// How well a torque limit `L` shared by every wheel explains `delta`: the smallest
/// `|delta + sum_j b_j sign(f_j) max(|f_j| - L, 0)|` over `L >= 0`. The prediction is
/// linear in `L` between consecutive `|f_j|`; each piece is minimized in closed form.
fn shared_limit_leftover<T: Real, const N: usize>(
    b: &nalgebra::SMatrix<T, 3, N>,
    forces: &SVector<T, N>,
    delta: &Vector3<T>,
) -> T {
    let mut best = delta.norm();
    // Breakpoints: 0 and every |f_j|.
    for lo_j in 0..=N {
        let lo = if lo_j == N { T::zero() } else { forces.get(lo_j).map_or(T::zero(), |f| f.abs()) };
        // Within [lo, next breakpoint above lo], the wheels with |f_j| > lo are active.
        let mut hi = T::of(f64::INFINITY);
        let mut a = *delta;
        let mut slope = Vector3::zeros();
        for (col, f) in b.column_iter().zip(forces.iter()) {
            let fa = f.abs();
            if fa > lo {
                hi = hi.min(fa);
                let sgn = if *f < T::zero() { -T::one() } else { T::one() };
                // delta + b_j sign(f_j) (|f_j| - L) = (delta + b_j f_j) - L b_j sign(f_j)
                a += col * *f;
                slope += col * sgn;
            }
        }
        let s2 = slope.norm_squared();
        let l = if s2 > T::zero() { (a.dot(&slope) / s2).max(lo).min(hi) } else { lo };
        let left = if l.is_finite() { (a - slope * l).norm() } else { continue };
        best = best.min(left);
    }
    best
}

/// A null vector of `b` (`b u = 0`) scaled to a largest entry of 1 in magnitude: the
/// column of the projector `I - B^T (B B^T)^-1 B` with the largest diagonal entry (for
/// four wheels every column is the same line). Zero when the null space is empty or `b`
/// is singular.
fn null_vector<T: Real, const N: usize>(b: &nalgebra::SMatrix<T, 3, N>) -> SVector<T, N> {
    let Some(gram) = (b * b.transpose()).try_inverse() else {
        return SVector::zeros();
    };
    let p = nalgebra::SMatrix::<T, N, N>::identity() - b.transpose() * gram * b;
    let (j, d) = p.diagonal().iter().enumerate().fold((0, T::zero()), |a, (k, d)| if *d > a.1 { (k, *d) } else { a });
    // A projector's diagonal is in [0, 1]; round-off leaves ~1e-7 (f32) where it is empty.
    let Some(col) = p.column_iter().nth(j).filter(|_| d > T::of(1e-3)) else {
        return SVector::zeros();
    };
    let big = col.iter().fold(T::zero(), |a, x| a.max(x.abs()));
    if big > T::zero() { col / big } else { SVector::zeros() }
}

/// `tanh` through `exp` of a non-positive argument (no overflow, no libm panic path).
fn tanh<T: Real>(x: T) -> T {
    let e = T::exp_nonpos(-T::of(2.0) * x.abs());
    let t = (T::one() - e) / (T::one() + e);
    if x < T::zero() { -t } else { t }
}
