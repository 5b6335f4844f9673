//! The controller and its step: control-law.md, steps 1 to 13.

use core::mem::MaybeUninit;

use nalgebra::{SMatrix, SVector, Vector3};

use crate::config::{Config, ConfigError, DtPolicy};
use crate::kinematics::Rotation;
pub use crate::law::Input;
use crate::law::{Tracking, norm3};
use crate::network::{self, Active, Book, INPUTS, Marks, Network, NetworkError, Pass};
use crate::wheels::{Allocation, WheelLayout};
use crate::{Faults, Real};

pub(crate) mod codec;
mod dormancy;
pub mod persist;
mod pool;

use pool::Pool;

/// Everything one step computed, term by term, so each can be logged and tuned.
///
/// `tau = network + feedback + robust + pd + model`. On a rejected step ([`Faults::REJECTED`]) every
/// vector is zero, `w_norm` is the unchanged weight norm, and `faults` says why.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct Output<T: Real> {
    /// Commanded body wrench `[Fx, Fy, Mz]`. Units: N, N, N m.
    pub tau: Vector3<T>,
    /// Network term `f_hat = W^T phi` (eq. 18), with the weights before this step's update.
    pub network: Vector3<T>,
    /// Feedback term `J^T Kd s` (eq. 17).
    pub feedback: Vector3<T>,
    /// Robust term `alpha` (eq. 23, with the boundary layer).
    pub robust: Vector3<T>,
    /// Parallel PD assist `beta J^T (kp e + kv de)`; zero when it is off or has faded.
    pub pd: Vector3<T>,
    /// A known part of the plant's model the caller added
    /// ([`Controller::step_with_model`]); zero from [`Controller::step`] and
    /// [`Controller::step_with_wheels`].
    pub model: Vector3<T>,
    /// Tracking error `e = q_d - q`, heading wrapped to (-pi, pi]. World frame.
    pub e: Vector3<T>,
    /// Velocity error `de = dq_d - J v`. World frame.
    pub de: Vector3<T>,
    /// Filtered error `s = de + lambda e` (eq. 7). World frame.
    pub s: Vector3<T>,
    /// Filtered error in the body frame, `s_b = J^T s`: what drives adaptation.
    pub s_b: Vector3<T>,
    /// `||W||_F` after this step (after the bound of step 13).
    pub w_norm: T,
    /// The `dt` the update actually used (after clamping), or 0 when nothing was updated.
    pub dt_used: T,
    /// Awake neurons after this step (`K` without dormancy).
    pub awake: usize,
    /// What went wrong or was limited in this step.
    pub faults: Faults,
}

impl<T: Real> Output<T> {
    fn rejected(faults: Faults, w_norm: T, awake: usize) -> Self {
        let z = Vector3::zeros();
        Self {
            tau: z,
            network: z,
            feedback: z,
            robust: z,
            pd: z,
            model: z,
            e: z,
            de: z,
            s: z,
            s_b: z,
            w_norm,
            dt_used: T::zero(),
            awake,
            faults: faults | Faults::REJECTED,
        }
    }
}

/// The direct adaptive RBF-NN controller of the paper, with `K` Gaussian neurons.
///
/// Construct it with [`Controller::new`], which validates the [`Config`] once; then call
/// [`Controller::step`] every control period. `step` never fails, never panics, never
/// allocates and never produces a non-finite value.
#[derive(Clone, Debug)]
pub struct Controller<T: Real, const K: usize> {
    config: Config<T>,
    /// The online network (the paper's RBF-NN-B).
    net: Network<T, K>,
    /// The prior (RBF-NN-A): B's starting point, its leak target when
    /// `leak_to_prior` is set, and what a reset restores.
    prior: Network<T, K>,
    /// Seconds of operation: the sum of the `dt` of accepted steps (the PD fade clock).
    elapsed: T,
    /// Kahan compensation of `elapsed`: in f32 a plain running sum of 1 ms steps drifts
    /// by 1 % after 17 minutes and stops at 2^15 s.
    elapsed_c: T,
    /// How long `||s||` has been above the divergence bound.
    diverging: T,
    /// What step 12 leaks toward when `leak_to_prior` is set: the prior's weights, with
    /// the rows of slots that novelty re-placed set to 0.
    leak: SMatrix<T, K, 3>,
    /// Dormancy's bookkeeping: which row holds which neuron, which are awake (all `K`
    /// without dormancy).
    pool: Pool<T, K>,
    /// The wrench of the previous [`Controller::step_with_wheels`] if its allocation
    /// saturated: this step's learning term is held for the outputs that would deepen it.
    saturated: Option<Vector3<T>>,
    /// `||W||_F^2`, kept in step with the weights (the update pass computes it for free).
    w_norm2: T,
    /// Hidden-layer output of the last accepted step.
    phi: SVector<T, K>,
    /// Largest magnitude any intermediate may have. Beyond it the step is refused with
    /// [`Faults::OUT_OF_RANGE`]: products of gains and such values could overflow.
    range: T,
    /// Largest `||W||_F` an update may produce: `sqrt(MAX / (3 K)) / 4`, so that every
    /// weight and the sum of their squares stay finite.
    w_safe: T,
}

/// The paper's network size: 25 neurons.
pub type PaperController<T> = Controller<T, 25>;

/// The terms of steps 9-11 that do not need the network, and the norms they use.
struct Terms<T: Real> {
    /// Step 9: `s_b = J^T s`.
    s_b: Vector3<T>,
    /// `||s||`.
    ns: T,
    /// `||s_b||`.
    nsb: T,
    /// Step 11's `J^T (kd s)`.
    feedback: Vector3<T>,
    /// The parallel PD assist (zero when off or faded).
    pd: Vector3<T>,
    /// Step 10's `alpha`.
    robust: Vector3<T>,
}

impl<T: Real, const K: usize> Controller<T, K> {
    /// Validates `config` and builds the controller: seeded random centers, widths from
    /// the config, zero weights.
    pub fn new(config: Config<T>) -> Result<Self, ConfigError> {
        config.validate()?;
        let inv = network::check_width(config.width).map_err(|_| ConfigError::OutOfRange { field: "width" })?;
        let net = Network::seeded(config.seed, config.center_range, config.width, inv);
        Ok(Self::with_networks(config, net))
    }

    /// [`Controller::new`] in place: validates `config` and builds the controller in
    /// `slot`, the same state bit for bit, without a copy of the whole controller on the
    /// stack (`new` returns it by value, which takes a few times its size there). For
    /// firmware that keeps the controller in a `static` or a linker section:
    ///
    /// ```
    /// use core::mem::MaybeUninit;
    /// use omr_core::{Config, Controller};
    ///
    /// let mut slot = MaybeUninit::<Controller<f32, 25>>::uninit();
    /// let ctrl = Controller::init_in(&mut slot, Config::paper()).expect("valid config");
    /// assert_eq!(ctrl.awake(), 25);
    /// ```
    ///
    /// A refused config (the same [`ConfigError`] as `new`'s) leaves `slot` as it was: not
    /// written, and still not initialised. Anything `slot` held before is overwritten
    /// without being dropped (a controller owns nothing that needs dropping).
    pub fn init_in(slot: &mut MaybeUninit<Self>, config: Config<T>) -> Result<&mut Self, ConfigError> {
        config.validate()?;
        let inv = network::check_width(config.width).map_err(|_| ConfigError::OutOfRange { field: "width" })?;
        let p = slot.as_mut_ptr();
        // SAFETY: `p` comes from `slot`, so it is valid and aligned for writing one `Self`.
        // All-zero bytes are a valid value of every field but `config` and `saturated`:
        // the others are `f32` / `f64` (what `Real` is sealed to), integers, `bool`s, and
        // arrays and nalgebra matrices of those (a matrix's other field is a zero-sized
        // marker). Those two are written next through raw pointers, with no reference to
        // the value made before it is whole; then every field is valid, so the slot is
        // initialised and `assume_init_mut` is sound.
        let c = unsafe {
            p.write_bytes(0, 1);
            core::ptr::addr_of_mut!((*p).config).write(config);
            core::ptr::addr_of_mut!((*p).saturated).write(None);
            slot.assume_init_mut()
        };
        c.build_in_place(inv);
        Ok(c)
    }

    /// The rest of [`Controller::init_in`], on a controller whose `config` is validated:
    /// every field as [`Controller::new`] sets it, written in place (element by element or
    /// by copies between fields, never through a temporary of a whole network).
    fn build_in_place(&mut self, inv: T) {
        let cfg = self.config;
        self.net.seed_in_place(cfg.seed, cfg.center_range, cfg.width, inv);
        self.prior.copy_from(&self.net);
        self.leak = self.net.weights;
        self.pool.init_in_place(cfg.dormancy.as_ref());
        self.saturated = None;
        self.elapsed = T::zero();
        self.elapsed_c = T::zero();
        self.diverging = T::zero();
        self.w_norm2 = T::zero();
        self.phi.fill(T::zero());
        let max = T::MAX;
        self.range = T::sqrt_fast(max) * T::of(1e-3);
        self.w_safe = T::sqrt_fast(max / T::of((3 * K.max(1)) as f64)) * T::of(0.25);
        self.restart();
    }

    /// Builds the controller around a prior network, typically NN-A fitted offline with
    /// [`fit`](crate::fit::fit): the online network B starts as a copy of it. Refused if
    /// the config is invalid or the prior's weights exceed `w_max`.
    ///
    /// With dormancy on, the prior's neurons (the rows with a non-zero weight; every row
    /// of a network from `fit`) are pinned and moved to the first rows, in their order,
    /// ahead of the rows with zero weights ([`neuron_ids`](Self::neuron_ids) gives each
    /// row's index in `prior`; without zero rows nothing moves).
    pub fn from_prior(config: Config<T>, prior: Network<T, K>) -> Result<Self, ConfigError> {
        config.validate()?;
        let n2 = network::frobenius2(&prior.weights);
        if !(n2.is_finite() && T::sqrt_fast(n2) <= config.w_max) {
            return Err(ConfigError::OutOfRange { field: "w_max" });
        }
        Ok(Self::with_networks(config, prior))
    }

    fn with_networks(config: Config<T>, net: Network<T, K>) -> Self {
        let max = T::MAX;
        let mut c = Self {
            config,
            prior: net.clone(),
            leak: net.weights,
            pool: Pool::new(config.dormancy.as_ref()),
            saturated: None,
            net,
            elapsed: T::zero(),
            elapsed_c: T::zero(),
            diverging: T::zero(),
            w_norm2: T::zero(),
            phi: SVector::zeros(),
            range: T::sqrt_fast(max) * T::of(1e-3),
            w_safe: T::sqrt_fast(max / T::of((3 * K.max(1)) as f64)) * T::of(0.25),
        };
        c.restart();
        c
    }

    /// The as-constructed adaptive state, from `prior` in the order it was given (row `i`
    /// holding neuron `i`): with dormancy, the pinned rows first (stable); B a copy of the
    /// prior, every neuron awake, no stamps, no placements, clocks, the divergence
    /// monitor and the anti-windup memory at zero.
    fn restart(&mut self) {
        let pin = self.config.dormancy.is_some();
        let has_weights = |net: &Network<T, K>, r: usize| (0..3).any(|j| net.weights[(r, j)] != T::zero());
        // Row order: the pinned rows first, then the others, each in their given order.
        // Filled in order through an iterator: exactly `K` rows go in (each row once), so
        // every slot is written and no index can run past the end.
        let mut order = [0u32; K];
        let mut slots = order.iter_mut();
        for keep in [true, false] {
            for r in 0..K {
                if (pin && has_weights(&self.prior, r)) == keep {
                    if let Some(slot) = slots.next() {
                        *slot = r as u32;
                    }
                }
            }
        }
        let pinned = if pin { (0..K).filter(|&r| has_weights(&self.prior, r)).count() } else { 0 };
        // Apply it: `at[r]` is the neuron now in row `r`.
        let mut at: [u32; K] = core::array::from_fn(|i| i as u32);
        for (i, &want) in order.iter().enumerate() {
            if let Some(s) = (i..K).find(|&s| at[s] == want) {
                self.prior.swap_rows(i, s);
                at.swap(i, s);
            }
        }
        self.pool.restart(&order, pinned);
        // Copied field by field: `self.net = self.prior.clone()` builds the copy on the
        // stack first (6.8 kB for f32, K = 100).
        self.net.copy_from(&self.prior);
        self.leak = self.prior.weights;
        self.saturated = None;
        self.elapsed = T::zero();
        self.elapsed_c = T::zero();
        self.diverging = T::zero();
        self.w_norm2 = network::frobenius2(&self.net.weights);
        self.phi = SVector::zeros();
    }

    /// The prior network (NN-A).
    pub fn prior(&self) -> &Network<T, K> {
        &self.prior
    }

    /// Seconds of operation so far (sum of the `dt` of accepted steps).
    pub fn elapsed(&self) -> T {
        self.elapsed
    }

    /// The validated configuration.
    pub fn config(&self) -> &Config<T> {
        &self.config
    }

    /// The network: centers, widths and weights.
    pub fn network(&self) -> &Network<T, K> {
        &self.net
    }

    /// Centers (K x 12), in scaled input units.
    pub fn centers(&self) -> &SMatrix<T, K, INPUTS> {
        self.net.centers()
    }

    /// Widths `sigma_i` (K).
    pub fn widths(&self) -> &SVector<T, K> {
        self.net.widths()
    }

    /// Output weights `W` (K x 3).
    pub fn weights(&self) -> &SMatrix<T, K, 3> {
        self.net.weights()
    }

    /// Number of awake neurons (`K` without dormancy). They are the first rows.
    pub fn awake(&self) -> usize {
        self.pool.awake
    }

    /// The permanent id of the neuron in each row (rows move when neurons sleep and wake;
    /// without dormancy row `i` holds neuron `i`).
    pub fn neuron_ids(&self) -> &[u32; K] {
        &self.pool.ids
    }

    /// Hidden-layer activations `phi` of the last accepted step (zeros before the first).
    pub fn phi(&self) -> &SVector<T, K> {
        &self.phi
    }

    /// `||W||_F`.
    pub fn weight_norm(&self) -> T {
        T::sqrt_fast(self.w_norm2)
    }

    /// Replaces the centers. Refused (state unchanged) if any entry is not finite.
    pub fn set_centers(&mut self, c: &SMatrix<T, K, INPUTS>) -> Result<(), NetworkError> {
        self.net.set_centers(c)
    }

    /// Replaces the widths. Refused (state unchanged) if any is not finite, not positive,
    /// or so small that `1 / (2 sigma^2)` overflows.
    pub fn set_widths(&mut self, w: &SVector<T, K>) -> Result<(), NetworkError> {
        self.net.set_widths(w)
    }

    /// Replaces the weights. Refused (state unchanged) if any entry is not finite or
    /// `||W||_F > w_max`.
    pub fn set_weights(&mut self, w: &SMatrix<T, K, 3>) -> Result<(), NetworkError> {
        self.w_norm2 = self.net.set_weights(w, self.config.w_max)?;
        self.pool.asleep_n2 = self.sleeping_norm2();
        Ok(())
    }

    /// Back to the start: the whole adaptive state as constructed. The online network
    /// becomes a copy of the prior (for a controller from [`Controller::new`], zero
    /// weights on the initial centers); the dormancy bookkeeping (rows in their
    /// constructed order, every neuron awake, stamps, used flags, placements undone, the
    /// wake cursor), the operation clock, the divergence monitor and the anti-windup
    /// memory restart. The next steps are bit-identical to a fresh controller's.
    pub fn reset(&mut self) {
        // Rows back in the prior's own order (`ids` is always a permutation of `0..K`:
        // swaps keep it one and a load refuses anything else); at most `K - 1` swaps.
        for r in 0..K {
            for _ in 0..K {
                let j = self.pool.ids[r] as usize;
                if j == r || j >= K {
                    break;
                }
                self.prior.swap_rows(r, j);
                self.pool.ids.swap(r, j);
            }
        }
        self.restart();
    }

    /// The online network becomes a copy of the prior; the clock keeps running.
    pub fn reset_to_prior(&mut self) {
        self.net.copy_from(&self.prior);
        self.leak = self.prior.weights;
        self.pool.asleep_n2 = self.sleeping_norm2();
        self.w_norm2 = network::frobenius2(&self.net.weights);
        self.phi = SVector::zeros();
        self.diverging = T::zero();
    }

    /// One control step (control-law.md, steps 1-13) over `dt` seconds.
    ///
    /// Refused, with a zero wrench and the state bit-identical, when any input or `dt` is
    /// not finite, when `dt <= 0`, when `dt > dt_max` under [`DtPolicy::Refuse`], or when
    /// an intermediate would leave the safe range (finite inputs near overflow). Under
    /// [`DtPolicy::Clamp`] a `dt` above `dt_max` runs as `dt_max`. If the weight update
    /// itself would leave the safe range, the wrench is still computed but the weights are
    /// held ([`Faults::ADAPTATION_HELD`]).
    pub fn step(&mut self, input: &Input<T>, dt: T) -> Output<T> {
        step_dispatched(self, input, dt)
    }

    /// The body of [`Controller::step`], compiled once per instruction set (see
    /// `step_dispatched`): with the network kernels inlined into it, the scalar work around
    /// them uses the same instruction set and overlaps with them. Each stage is a method
    /// named after the contract's steps (control-law.md), in their order.
    #[inline(always)]
    fn step_body(&mut self, input: &Input<T>, dt: T) -> Output<T> {
        let mut faults = Faults::empty();
        // Refusals before step 1, and the `dt` the update uses.
        let dt = match self.refuse_or_clamp(input, dt, &mut faults) {
            Ok(dt) => dt,
            Err(rejected) => return rejected,
        };
        let rot = Rotation::new(input.q[2]);
        // Steps 1-5: errors and the virtual reference.
        let tr = Tracking::new(&rot, input, &self.config.lam);
        // Step 6: the network input.
        let x = self.network_input(&tr, input);
        // Steps 9-11, the parts that do not need the network.
        let terms = self.terms(&rot, &tr);
        // Refusal: an intermediate outside the safe range.
        if !self.in_range(&x, &tr, &terms) {
            return Output::rejected(faults | Faults::OUT_OF_RANGE, self.weight_norm(), self.pool.awake);
        }
        // Around the contract: the operation clock (first: the network pass stamps the rows
        // dormancy finds near with the time after this step; nothing before it reads it).
        self.tick(dt);
        // Steps 7, 8, 12 and 13: the hidden layer, `f_hat` and the adaptive law in one pass
        // (with dormancy, also rule 1's bookkeeping).
        let (network, w_norm, marks) = self.network_pass(&x, &terms, dt, &mut faults);
        // Step 11: the control.
        let mut tau = network + terms.feedback + terms.robust;
        if self.config.pd.is_some() {
            tau += terms.pd;
        }
        // Around the contract: dormancy, the divergence monitor.
        let mut w_norm = w_norm;
        if let Some(d) = self.config.dormancy {
            if self.dormancy_step(&d, &x, terms.ns, marks) {
                w_norm = self.weight_norm();
            }
        }
        if self.divergence_monitor(terms.ns, dt) {
            w_norm = self.weight_norm();
            faults |= Faults::PRIOR_RESET;
        }
        let Tracking { e, de, s, .. } = tr;
        let Terms { feedback, robust, pd, s_b, .. } = terms;
        Output {
            tau,
            network,
            feedback,
            robust,
            pd,
            model: Vector3::zeros(),
            e,
            de,
            s,
            s_b,
            w_norm,
            dt_used: dt,
            awake: self.pool.awake,
            faults,
        }
    }

    /// The refusals before step 1 (a non-finite input or `dt`, `dt <= 0`, `dt > dt_max`
    /// under [`DtPolicy::Refuse`]) as the rejected output; otherwise the `dt` to use
    /// (clamped to `dt_max` under [`DtPolicy::Clamp`], flagged in `faults`).
    #[inline(always)]
    fn refuse_or_clamp(&self, input: &Input<T>, dt: T, faults: &mut Faults) -> Result<T, Output<T>> {
        let cfg = &self.config;
        if !input.all_finite() {
            *faults |= Faults::INPUT_NOT_FINITE;
        }
        if !dt.is_finite() {
            *faults |= Faults::DT_NOT_FINITE;
        } else if dt <= T::zero() {
            *faults |= Faults::DT_NOT_POSITIVE;
        }
        if !faults.is_empty() {
            return Err(Output::rejected(*faults, self.weight_norm(), self.pool.awake));
        }
        if dt > cfg.dt_max {
            *faults |= Faults::DT_ABOVE_MAX;
            match cfg.dt_policy {
                DtPolicy::Clamp => Ok(cfg.dt_max),
                DtPolicy::Refuse => Err(Output::rejected(*faults, self.weight_norm(), self.pool.awake)),
            }
        } else {
            Ok(dt)
        }
    }

    /// Step 6: `x = [dv_r, v_r, v, q] * input_scale`.
    #[inline(always)]
    fn network_input(&self, tr: &Tracking<T>, input: &Input<T>) -> [T; INPUTS] {
        let sc = &self.config.input_scale;
        let (q, v) = (&input.q, &input.v);
        let mut x = [T::zero(); INPUTS];
        for k in 0..3 {
            x[k] = tr.dv_r[k] * sc[k];
            x[3 + k] = tr.v_r[k] * sc[3 + k];
            x[6 + k] = v[k] * sc[6 + k];
            x[9 + k] = q[k] * sc[9 + k];
        }
        x
    }

    /// Steps 9-11 without the network: `s_b` (step 9), the robust term (step 10), the
    /// feedback term of step 11, and the PD assist of the learning stage.
    #[inline(always)]
    fn terms(&self, rot: &Rotation<T>, tr: &Tracking<T>) -> Terms<T> {
        let cfg = &self.config;
        let jt = |x: &Vector3<T>| rot.to_body(x);
        let s_b = jt(&tr.s);
        let ns = norm3(&tr.s);
        let nsb = norm3(&s_b);
        let feedback = jt(&cfg.kd.component_mul(&tr.s));
        let pd = match &cfg.pd {
            Some(pd) if self.elapsed < pd.fade => {
                let beta = (T::one() + (T::pi() * self.elapsed / pd.fade).cos_libm()) * T::of(0.5);
                jt(&(pd.kp.component_mul(&tr.e) + pd.kv.component_mul(&tr.de))) * beta
            }
            _ => Vector3::zeros(),
        };
        let robust = if nsb == T::zero() {
            Vector3::zeros()
        } else {
            let den = if nsb > cfg.boundary_layer { nsb } else { cfg.boundary_layer };
            // Unit-bounded first: (eps_n + d_b) / den alone can overflow for a small den.
            (s_b / den) * (cfg.eps_n + cfg.d_b)
        };
        Terms { s_b, ns, nsb, feedback, pd, robust }
    }

    /// Finite inputs can still be large enough for a product of them to overflow. When all
    /// of these are bounded by `range`, every product of the step stays finite.
    #[inline(always)]
    fn in_range(&self, x: &[T; INPUTS], tr: &Tracking<T>, terms: &Terms<T>) -> bool {
        let r = self.range;
        let in_range = |v: &Vector3<T>| v.iter().all(|x| x.abs() <= r);
        x.iter().all(|x| x.abs() <= r)
            && [&tr.e, &tr.de, &tr.s, &terms.feedback, &tr.ddq_r, &terms.pd].iter().all(|v| in_range(v))
            && terms.ns <= r
    }

    /// Steps 7, 8 and 12-13: the hidden layer and one fused pass over `W`, then the weight
    /// bound. Returns `f_hat` (with the weights before the update) and `||W||_F` after.
    /// The update's growth is bounded by `|w_new| <= |w| (1 + dt g zeta ||s||) + dt g |s_b|`,
    /// checked against `w_safe` before anything runs: beyond it the weights are held
    /// ([`Faults::ADAPTATION_HELD`]) and only `f_hat` is computed. With dormancy the pass
    /// also does rule 1's bookkeeping (stamps, used flags) and returns what it found.
    #[inline(always)]
    fn network_pass(
        &mut self,
        x: &[T; INPUTS],
        terms: &Terms<T>,
        dt: T,
        faults: &mut Faults,
    ) -> (Vector3<T>, T, Marks<T>) {
        let cfg = &self.config;
        let (ns, nsb, s_b) = (terms.ns, terms.nsb, terms.s_b);
        // Pinned neurons are never masked; while there are any, the far mask is off for
        // every awake row (the rows that can sleep still do, by the stamps of rule 2).
        let act = match &cfg.dormancy {
            Some(d) if self.pool.pinned == 0 => Active { active: self.pool.awake, threshold: d.activation_threshold },
            Some(_) => Active { active: self.pool.awake, threshold: T::zero() },
            None => Active::all(K),
        };
        let dtg = cfg.gamma * dt;
        let g_max = dtg.max();
        let wn = self.weight_norm();
        // The leak coefficient dt g zeta ||s|| must itself be finite: 1 - inf times a zero
        // weight would be NaN even though the growth bound (which multiplies it by ||W||) is 0.
        let leak = (g_max * cfg.zeta) * ns;
        let growth = wn + leak * wn + g_max * nsb;
        let held = !(leak <= self.w_safe && growth.is_finite() && growth <= self.w_safe);
        let pass = if held {
            *faults |= Faults::ADAPTATION_HELD;
            Pass::Output
        } else {
            // In the order the guard above used: zeta * ||s|| alone can overflow.
            let c = (dtg * cfg.zeta) * ns;
            let a = Vector3::repeat(T::one()) - c;
            let mut b = dtg.component_mul(&s_b);
            // Anti-windup: while the wheels saturate, do not learn in the direction that
            // deepens the saturation (an output whose s_b has the sign of the saturated wrench).
            if let Some(t) = self.saturated {
                for j in 0..3 {
                    if s_b[j] * t[j] > T::zero() {
                        b[j] = T::zero();
                        *faults |= Faults::ANTI_WINDUP;
                    }
                }
            }
            if cfg.leak_to_prior { Pass::UpdateToward { a, b, c } } else { Pass::Update { a, b } }
        };
        let (net, phi, target) = (&mut self.net, &mut self.phi, &self.leak);
        let (f_hat, n2, marks) = match &cfg.dormancy {
            Some(d) => {
                let (now, track) = (self.elapsed, self.pool.never_used > 0);
                let pool = &mut self.pool;
                let mut book = Book::new(&mut pool.stamp, &mut pool.used, d.activation_threshold, now, track);
                let (f_hat, n2) = network::pass_dormant_body(x, net, phi, &pass, target, &act, &mut book);
                (f_hat, n2, book.marks())
            }
            None => {
                let (f_hat, n2) = network::pass_body(x, net, phi, &pass, target, &act);
                (f_hat, n2, Marks { max: T::zero(), fresh: 0 })
            }
        };
        if held {
            return (f_hat, wn, marks);
        }
        // The passes see the awake rows only; sleeping weights are unchanged but count
        // toward the bound (step 13 scales them too).
        self.w_norm2 = n2 + self.pool.asleep_n2;
        self.weight_bound(faults);
        (f_hat, self.weight_norm(), marks)
    }

    /// Step 13: a computed norm a few ulps below `w_max` can hide an exact one above it, so
    /// the bound acts from 4 eps below, and scales to 8 eps below.
    #[inline(always)]
    fn weight_bound(&mut self, faults: &mut Faults) {
        let w_max = self.config.w_max;
        let norm = T::sqrt_fast(self.w_norm2);
        if norm > w_max * (T::one() - T::of(4.0) * T::EPS) {
            // Scale a hair below w_max so that round-off never leaves ||W|| above it.
            let k = w_max / norm * (T::one() - T::of(8.0) * T::EPS);
            network::scale_weights(&mut self.net.weights, k);
            self.w_norm2 = network::frobenius2(&self.net.weights);
            self.pool.asleep_n2 = self.sleeping_norm2();
            *faults |= Faults::WEIGHT_BOUND;
        }
    }

    /// Adds `dt` to the operation clock, a compensated (Kahan) sum: `elapsed_c` holds what
    /// the last additions rounded off.
    #[inline(always)]
    fn tick(&mut self, dt: T) {
        let y = dt - self.elapsed_c;
        let t = self.elapsed + y;
        if t.is_finite() && (t - self.elapsed).is_finite() {
            self.elapsed_c = (t - self.elapsed) - y;
            self.elapsed = t;
        } else {
            // Saturates at the largest finite time (reachable only with dt_max near MAX).
            self.elapsed = T::MAX;
            self.elapsed_c = T::zero();
        }
    }

    /// The divergence monitor ([`Divergence`](crate::Divergence)): true when it resets the
    /// online network to the prior in this step (acting from the next step on: this step's
    /// wrench is already computed).
    #[inline(always)]
    fn divergence_monitor(&mut self, ns: T, dt: T) -> bool {
        let Some(d) = self.config.divergence else { return false };
        if ns > d.s_bound {
            self.diverging += dt;
            // Trips at the step whose end is nearest the window: a plain `>=` on the
            // running sum of dt trips a step late whenever round-off leaves it just short.
            if self.diverging + dt * T::of(0.5) >= d.window {
                self.reset_to_prior();
                return true;
            }
        } else {
            self.diverging = T::zero();
        }
        false
    }
}

impl<T: Real, const K: usize> Controller<T, K> {
    /// A step followed by the wheel allocation of its wrench
    /// ([`WheelLayout::allocate`]: minimum-norm torques, scaled as a whole to the torque
    /// limit).
    ///
    /// Adaptation under saturation: when this allocation had to scale the wrench down,
    /// the *next* step holds the learning term `dt phi s_b[j] gamma_j` of every output `j`
    /// with `s_b[j] * tau[j] > 0`, i.e. the outputs whose learning would push the wrench
    /// further into the limit ([`Faults::ANTI_WINDUP`]); the e-modification leak still
    /// acts, so `||W||` cannot grow from them. Outputs pulling out of saturation keep
    /// learning. A rejected step allocates zero torques and leaves this state as it was.
    pub fn step_with_wheels<const N: usize>(
        &mut self,
        input: &Input<T>,
        dt: T,
        wheels: &WheelLayout<T, N>,
    ) -> (Output<T>, Allocation<T, N>) {
        let out = self.step(input, dt);
        self.allocate(out, wheels)
    }

    /// [`Controller::step_with_wheels`] with a known part of the plant's model added to
    /// the wrench: `tau = network + feedback + robust + pd + model(tracking)`, where
    /// `model` is evaluated on this step's steps 1-5 ([`Tracking`]: errors, `s`, and the
    /// virtual reference `v_r`, `dv_r` in the body frame) and the sum is what the wheels
    /// are allocated, so the anti-windup judges the whole wrench.
    ///
    /// What it is for: a term the network cannot represent with its `K` smooth neurons,
    /// such as the Coulomb rolling resistance `F_c(v_r)` of the wheels, whose sign switches
    /// within millimetres per second of a velocity reversal. With it given, the network
    /// learns only what the model lacks (omr-sim's `rbf` adds the nominal Coulomb
    /// resistance this way; docs/results.md, "Learning against the model"). Added as in a
    /// computed-torque law, at `v_r`: a monotone `F_c` keeps the error dynamics passive.
    ///
    /// The model wrench counts as an input: when it is not finite the step is refused
    /// with [`Faults::INPUT_NOT_FINITE`], when an entry exceeds the controller's safe range
    /// with [`Faults::OUT_OF_RANGE`]; refused steps leave the state unchanged and allocate
    /// zero torques. `model` is not called when the input itself is not finite.
    pub fn step_with_model<const N: usize>(
        &mut self,
        input: &Input<T>,
        dt: T,
        wheels: &WheelLayout<T, N>,
        model: impl FnOnce(&Tracking<T>) -> Vector3<T>,
    ) -> (Output<T>, Allocation<T, N>) {
        let m = if input.all_finite() {
            model(&Tracking::new(&Rotation::new(input.q[2]), input, &self.config.lam))
        } else {
            Vector3::zeros()
        };
        let refusal = if !m.iter().all(|x| x.is_finite()) {
            Some(Faults::INPUT_NOT_FINITE)
        } else if !m.iter().all(|x| x.abs() <= self.range) {
            Some(Faults::OUT_OF_RANGE)
        } else {
            None
        };
        if let Some(f) = refusal {
            let out = Output::rejected(f, self.weight_norm(), self.pool.awake);
            return (out, wheels.allocate(&out.tau));
        }
        let mut out = self.step(input, dt);
        if !out.faults.is_rejected() {
            // Both within `range`, far below overflow: the sum is finite.
            out.model = m;
            out.tau += m;
        }
        self.allocate(out, wheels)
    }

    /// The allocation of a step's wrench, and the saturation state the next step's
    /// anti-windup reads (unchanged by a rejected step).
    fn allocate<const N: usize>(
        &mut self,
        mut out: Output<T>,
        wheels: &WheelLayout<T, N>,
    ) -> (Output<T>, Allocation<T, N>) {
        let alloc = wheels.allocate(&out.tau);
        if !out.faults.is_rejected() {
            self.saturated = alloc.saturated().then_some(out.tau);
            if alloc.saturated() {
                out.faults |= Faults::SATURATED;
            }
        }
        (out, alloc)
    }
}

#[inline(always)]
fn step_body<T: Real, const K: usize>(c: &mut Controller<T, K>, input: &Input<T>, dt: T) -> Output<T> {
    c.step_body(input, dt)
}

network::dispatched! {
    /// The whole step on the best instruction set of this CPU (one dispatch per step; the
    /// copies perform the same IEEE operations in the same order, so they agree bit for bit).
    fn step_dispatched / step_on(c: &mut Controller<T, K>, input: &Input<T>, dt: T) -> Output<T> = step_body
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Dormancy;
    use crate::network::{Isa, Kernel};
    use nalgebra::Vector3;

    fn bits<T: Real>(v: &[T]) -> impl Iterator<Item = u64> + '_ {
        v.iter().map(|x| x.to_f64().to_bits())
    }

    /// Step `k` (10 ms apart) of a moving reference with a tracking error that changes, so
    /// that neurons sleep and wake with dormancy.
    fn moving<T: Real>(k: usize) -> Input<T> {
        let t = k as f64 * 0.01;
        let v3 = |x: f64, y: f64, z: f64| Vector3::new(T::of(x), T::of(y), T::of(z));
        Input {
            q: v3(0.3 * t.sin(), 0.1 * t, 0.2 * (0.7 * t).cos()),
            v: v3(0.3 * t.cos(), 0.1, -0.14 * (0.7 * t).sin()),
            q_d: v3(t.sin(), 0.2 * t, 0.0),
            dq_d: v3(t.cos(), 0.2, 0.0),
            ddq_d: v3(-t.sin(), 0.0, 0.0),
        }
    }

    /// Every instruction-set copy of the step agrees bit for bit with the baseline copy:
    /// outputs and state over a few hundred steps of a moving reference, with the plain law
    /// and with dormancy, the prior leak and the PD assist on.
    fn copies_agree<T: Real, const K: usize>(cfg: Config<T>) -> usize {
        let kernels = [Kernel::get(Isa::Avx2), Kernel::get(Isa::Avx512)];
        let base = Kernel::get(Isa::Baseline).expect("the baseline always runs");
        let mut compared = 0;
        for kernel in kernels.into_iter().flatten() {
            let mut a = Controller::<T, K>::new(cfg).expect("valid config");
            let mut b = a.clone();
            for k in 0..400 {
                let input = moving::<T>(k);
                let dt = T::of(1e-3);
                let oa = step_on(base, &mut a, &input, dt);
                let ob = step_on(kernel, &mut b, &input, dt);
                let terms = |o: &Output<T>| {
                    let mut v = [T::zero(); 28];
                    for (i, t) in
                        [o.tau, o.network, o.feedback, o.robust, o.pd, o.e, o.de, o.s, o.s_b].iter().enumerate()
                    {
                        v[3 * i..3 * i + 3].copy_from_slice(t.as_slice());
                    }
                    v[27] = o.w_norm;
                    v
                };
                assert!(bits(&terms(&oa)).eq(bits(&terms(&ob))), "{:?}, step {k}", kernel.isa());
                assert_eq!((oa.awake, oa.faults), (ob.awake, ob.faults));
                assert!(bits(a.weights().as_slice()).eq(bits(b.weights().as_slice())));
                assert!(bits(a.phi().as_slice()).eq(bits(b.phi().as_slice())));
            }
            compared += 1;
        }
        compared
    }

    /// `init_in` builds what `new` builds: the same saved state byte for byte (from storage
    /// full of garbage), the same outputs, weights and `phi` bit for bit over steps of a
    /// moving reference (neurons sleep and wake with dormancy); a refused config returns
    /// `new`'s error and leaves the slot as it was.
    fn init_in_matches_new<T: Real, const K: usize>(cfg: Config<T>) {
        let mut a = Controller::<T, K>::new(cfg).expect("valid config");
        let mut slot = MaybeUninit::<Controller<T, K>>::uninit();
        // SAFETY: writes bytes (any bytes) into the slot's own storage, which is
        // `size_of::<Controller<T, K>>()` bytes long; nothing reads them as a controller.
        unsafe { slot.as_mut_ptr().cast::<u8>().write_bytes(0xa5, core::mem::size_of::<Controller<T, K>>()) };
        let b = Controller::init_in(&mut slot, cfg).expect("valid config");
        let mut sa = [0u8; 16384];
        let mut sb = [0u8; 16384];
        let n = a.save(&mut sa).unwrap();
        assert_eq!(b.save(&mut sb).unwrap(), n);
        assert!(sa[..n] == sb[..n], "saved states differ, K = {K}");
        for k in 0..300 {
            let input = moving::<T>(k);
            let (oa, ob) = (a.step(&input, T::of(1e-3)), b.step(&input, T::of(1e-3)));
            let all = |o: &Output<T>| [o.tau, o.network, o.feedback, o.robust, o.pd, o.e, o.de, o.s, o.s_b];
            for (x, y) in all(&oa).iter().zip(all(&ob).iter()) {
                assert!(bits(x.as_slice()).eq(bits(y.as_slice())), "step {k}, K = {K}");
            }
            assert_eq!(
                (oa.awake, oa.faults, oa.w_norm.to_f64().to_bits()),
                (ob.awake, ob.faults, ob.w_norm.to_f64().to_bits())
            );
            assert!(bits(a.weights().as_slice()).eq(bits(b.weights().as_slice())));
            assert!(bits(a.phi().as_slice()).eq(bits(b.phi().as_slice())));
        }
        let n = a.save(&mut sa).unwrap();
        // Refused: `new`'s error, and the slot (holding a stepped controller) unchanged.
        let mut bad = cfg;
        bad.width = T::zero();
        let want = Controller::<T, K>::new(bad).map(|_| ()).unwrap_err();
        let mut held = MaybeUninit::new(a);
        assert_eq!(Controller::init_in(&mut held, bad).map(|_| ()), Err(want));
        // SAFETY: `held` was initialised by `MaybeUninit::new`, and the refused `init_in`
        // did not write it.
        let held = unsafe { held.assume_init_ref() };
        assert_eq!(held.save(&mut sb).unwrap(), n);
        assert!(sa[..n] == sb[..n], "a refused init_in changed the slot, K = {K}");
    }

    #[test]
    fn init_in_builds_what_new_builds() {
        let mut dormant = Config::<f64>::paper();
        dormant.dormancy = Some(Dormancy::default());
        let mut dormant32 = Config::<f32>::paper();
        dormant32.dormancy = Some(Dormancy { sleep_after: 0.05, ..Dormancy::default() });
        init_in_matches_new::<f32, 25>(Config::paper());
        init_in_matches_new::<f32, 25>(dormant32);
        init_in_matches_new::<f32, 100>(Config::improved());
        init_in_matches_new::<f64, 25>(dormant);
        init_in_matches_new::<f64, 25>(Config::improved());
        init_in_matches_new::<f64, 3>(dormant);
        init_in_matches_new::<f32, 9>(dormant32);
    }

    #[test]
    fn every_instruction_set_copy_of_the_step_is_bit_identical() {
        let mut improved = Config::<f64>::paper();
        improved.dormancy = Some(Dormancy::default());
        improved.leak_to_prior = true;
        let mut improved32 = Config::<f32>::paper();
        improved32.dormancy = Some(Dormancy::default());
        let n = copies_agree::<f64, 25>(Config::paper())
            + copies_agree::<f64, 100>(improved)
            + copies_agree::<f32, 25>(Config::paper())
            + copies_agree::<f64, 3>(Config::paper())
            + copies_agree::<f32, 400>(improved32)
            + copies_agree::<f32, 400>(Config::improved());
        // These machines have AVX2 and AVX-512: both copies are compared in every case.
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        if std::arch::is_x86_feature_detected!("avx2") {
            assert!(n >= 6, "compared {n} copies");
        }
        // Without std only the baseline copy exists.
        #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
        assert_eq!(n, 0);
    }
}
