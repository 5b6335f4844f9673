//! The controller and its step: control-law.md, steps 1 to 13.

use nalgebra::{SMatrix, SVector, Vector3};

use crate::config::{Config, ConfigError, Dormancy, DtPolicy};
use crate::kinematics::Rotation;
use crate::network::{self, Active, INPUTS, Network, NetworkError, Pass};
use crate::wheels::{Allocation, WheelLayout};
use crate::{Faults, Real};

pub mod persist;

/// What the controller measures and is asked to follow at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Input<T: Real> {
    /// Measured pose `[x, y, phi]` in the world frame. Units: m, m, rad.
    pub q: Vector3<T>,
    /// Measured velocity `[vx, vy, w]` in the body frame. Units: m/s, m/s, rad/s.
    pub v: Vector3<T>,
    /// Desired pose, world frame. Units: m, m, rad.
    pub q_d: Vector3<T>,
    /// Desired velocity `dq_d/dt`, world frame. Units: m/s, m/s, rad/s.
    pub dq_d: Vector3<T>,
    /// Desired acceleration `d^2 q_d/dt^2`, world frame. Units: m/s^2, m/s^2, rad/s^2.
    pub ddq_d: Vector3<T>,
}

impl<T: Real> Input<T> {
    /// All five vectors zero.
    pub fn zeros() -> Self {
        let z = Vector3::zeros();
        Self { q: z, v: z, q_d: z, dq_d: z, ddq_d: z }
    }

    fn all_finite(&self) -> bool {
        [&self.q, &self.v, &self.q_d, &self.dq_d, &self.ddq_d].iter().all(|v| v.iter().all(|x| x.is_finite()))
    }
}

/// Everything one step computed, term by term, so each can be logged and tuned.
///
/// `tau = network + feedback + robust + pd`. On a rejected step ([`Faults::REJECTED`]) every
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
    /// Dormancy: the awake neurons are the slots `0..awake` (all `K` without dormancy).
    awake: usize,
    /// Dormancy: the slots `0..pinned` hold the prior's neurons (non-zero weights in the
    /// prior), which are never masked, put to sleep or re-placed (see [`Dormancy`]).
    pinned: usize,
    /// Per slot: the operation time at which it last reached the activation threshold
    /// (awake), or went to sleep (asleep).
    stamp: SVector<T, K>,
    /// Per slot: has its activation ever reached the threshold (or was it placed)?
    used: [bool; K],
    /// At least the number of slots not `used` (exact unless something outside the
    /// dormancy code marked slots used): novelty skips its search for one when it is 0.
    never_used: usize,
    /// Per slot: a permanent id (slots move when neurons sleep and wake).
    ids: [u32; K],
    /// Per id: its slot, the inverse of `ids`, kept in step by every swap. Only used while
    /// some neuron sleeps; rebuilt from `ids` when one falls asleep with all awake, and by
    /// a load (which replaces `ids` wholesale).
    rows: [u32; K],
    /// The id the round-robin wake test (rule 3) looks at next.
    wake_cursor: usize,
    /// `sum of squares` of the sleeping neurons' weights, which the passes do not see.
    asleep_n2: T,
    /// `-ln(activation_threshold)`: a sleeping neuron with `d^2 / (2 sigma^2)` at most
    /// this is near enough to wake.
    cutoff: T,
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

impl<T: Real, const K: usize> Controller<T, K> {
    /// Validates `config` and builds the controller: seeded random centres, widths from
    /// the config, zero weights.
    pub fn new(config: Config<T>) -> Result<Self, ConfigError> {
        config.validate()?;
        let inv = network::check_width(config.width).map_err(|_| ConfigError::OutOfRange { field: "width" })?;
        let net = Network::seeded(config.seed, config.centre_range, config.width, inv);
        Ok(Self::with_networks(config, net))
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
            awake: K,
            pinned: 0,
            stamp: SVector::zeros(),
            used: [false; K],
            never_used: K,
            ids: core::array::from_fn(|i| i as u32),
            rows: core::array::from_fn(|i| i as u32),
            wake_cursor: 0,
            asleep_n2: T::zero(),
            saturated: None,
            cutoff: match &config.dormancy {
                Some(d) if d.activation_threshold > T::zero() => -d.activation_threshold.ln_libm(),
                _ => T::of(f64::INFINITY),
            },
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
        self.pinned = if pin { (0..K).filter(|&r| has_weights(&self.prior, r)).count() } else { 0 };
        // Apply it: `at[r]` is the neuron now in row `r`.
        let mut at: [u32; K] = core::array::from_fn(|i| i as u32);
        for (i, &want) in order.iter().enumerate() {
            if let Some(s) = (i..K).find(|&s| at[s] == want) {
                self.prior.swap_rows(i, s);
                at.swap(i, s);
            }
        }
        self.ids = order;
        for (r, &id) in order.iter().enumerate() {
            if let Some(slot) = self.rows.get_mut(id as usize) {
                *slot = r as u32;
            }
        }
        self.net = self.prior.clone();
        self.leak = self.prior.weights;
        self.awake = K;
        self.stamp = SVector::zeros();
        // Pinned neurons count as used: novelty never takes them for a new placement.
        self.used = core::array::from_fn(|r| r < self.pinned);
        self.never_used = K - self.pinned;
        self.wake_cursor = 0;
        self.asleep_n2 = T::zero();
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

    /// The network: centres, widths and weights.
    pub fn network(&self) -> &Network<T, K> {
        &self.net
    }

    /// Centres (K x 12), in scaled input units.
    pub fn centres(&self) -> &SMatrix<T, K, INPUTS> {
        self.net.centres()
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
        self.awake
    }

    /// The permanent id of the neuron in each row (rows move when neurons sleep and wake;
    /// without dormancy row `i` holds neuron `i`).
    pub fn neuron_ids(&self) -> &[u32; K] {
        &self.ids
    }

    /// Hidden-layer activations `phi` of the last accepted step (zeros before the first).
    pub fn phi(&self) -> &SVector<T, K> {
        &self.phi
    }

    /// `||W||_F`.
    pub fn weight_norm(&self) -> T {
        T::sqrt_fast(self.w_norm2)
    }

    /// Replaces the centres. Refused (state unchanged) if any entry is not finite.
    pub fn set_centres(&mut self, c: &SMatrix<T, K, INPUTS>) -> Result<(), NetworkError> {
        self.net.set_centres(c)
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
        self.asleep_n2 = self.sleeping_norm2();
        Ok(())
    }

    /// Back to the start: the whole adaptive state as constructed. The online network
    /// becomes a copy of the prior (for a controller from [`Controller::new`], zero
    /// weights on the initial centres); the dormancy bookkeeping (rows in their
    /// constructed order, every neuron awake, stamps, used flags, placements undone, the
    /// wake cursor), the operation clock, the divergence monitor and the anti-windup
    /// memory restart. The next steps are bit-identical to a fresh controller's.
    pub fn reset(&mut self) {
        // Rows back in the prior's own order (`ids` is always a permutation of `0..K`:
        // swaps keep it one and a load refuses anything else); at most `K - 1` swaps.
        for r in 0..K {
            for _ in 0..K {
                let j = self.ids[r] as usize;
                if j == r || j >= K {
                    break;
                }
                self.prior.swap_rows(r, j);
                self.ids.swap(r, j);
            }
        }
        self.restart();
    }

    /// The online network becomes a copy of the prior; the clock keeps running.
    pub fn reset_to_prior(&mut self) {
        self.net = self.prior.clone();
        self.leak = self.prior.weights;
        self.asleep_n2 = self.sleeping_norm2();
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
    /// them uses the same instruction set and overlaps with them.
    #[inline(always)]
    fn step_body(&mut self, input: &Input<T>, dt: T) -> Output<T> {
        let cfg = &self.config;
        let mut faults = Faults::empty();
        if !input.all_finite() {
            faults |= Faults::INPUT_NOT_FINITE;
        }
        if !dt.is_finite() {
            faults |= Faults::DT_NOT_FINITE;
        } else if dt <= T::zero() {
            faults |= Faults::DT_NOT_POSITIVE;
        }
        if !faults.is_empty() {
            return Output::rejected(faults, self.weight_norm(), self.awake);
        }
        let dt = if dt > cfg.dt_max {
            faults |= Faults::DT_ABOVE_MAX;
            match cfg.dt_policy {
                DtPolicy::Clamp => cfg.dt_max,
                DtPolicy::Refuse => return Output::rejected(faults, self.weight_norm(), self.awake),
            }
        } else {
            dt
        };

        let Input { q, v, q_d, dq_d, ddq_d } = *input;
        let rot = Rotation::new(q[2]);
        let jt = |x: &Vector3<T>| rot.to_body(x);

        // Steps 1-5.
        let mut e = q_d - q;
        e[2] = wrap_angle(e[2]);
        let de = dq_d - rot.to_world(&v);
        let le = cfg.lam.component_mul(&e);
        let s = de + le;
        let dq_r = dq_d + le;
        let ddq_r = ddq_d + cfg.lam.component_mul(&de);
        let v_r = jt(&dq_r);
        let dv_r = jt(&(ddq_r - rot.derivative_times(v[2], &v_r)));

        // Step 6.
        let sc = &cfg.input_scale;
        let mut x = [T::zero(); INPUTS];
        for k in 0..3 {
            x[k] = dv_r[k] * sc[k];
            x[3 + k] = v_r[k] * sc[3 + k];
            x[6 + k] = v[k] * sc[6 + k];
            x[9 + k] = q[k] * sc[9 + k];
        }

        // Steps 9-11, the parts that do not need the network.
        let s_b = jt(&s);
        let ns = norm3(&s);
        let nsb = norm3(&s_b);
        let feedback = jt(&cfg.kd.component_mul(&s));
        let pd = match &cfg.pd {
            Some(pd) if self.elapsed < pd.fade => {
                let beta = (T::one() + (T::pi() * self.elapsed / pd.fade).cos_libm()) * T::of(0.5);
                jt(&(pd.kp.component_mul(&e) + pd.kv.component_mul(&de))) * beta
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

        // Finite inputs can still be large enough for a product of them to overflow. All
        // of these are bounded by `range`, so every product below stays finite.
        let r = self.range;
        let in_range = |v: &Vector3<T>| v.iter().all(|x| x.abs() <= r);
        let ok = x.iter().all(|x| x.abs() <= r)
            && [&e, &de, &s, &feedback, &ddq_r, &pd].iter().all(|v| in_range(v))
            && ns <= r;
        if !ok {
            return Output::rejected(faults | Faults::OUT_OF_RANGE, self.weight_norm(), self.awake);
        }

        // Steps 7, 8 and 12-13 (the hidden layer and one fused pass over W). The update's
        // growth is bounded by |w_new| <= |w| (1 + dt g zeta ||s||) + dt g |s_b|, checked
        // against `w_safe` before anything runs.
        // Pinned neurons are never masked; while there are any, the far mask is off for
        // every awake row (the rows that can sleep still do, by the stamps of rule 2).
        let act = match &cfg.dormancy {
            Some(d) if self.pinned == 0 => Active { active: self.awake, threshold: d.activation_threshold },
            Some(_) => Active { active: self.awake, threshold: T::zero() },
            None => Active::all(K),
        };
        let dtg = cfg.gamma * dt;
        let g_max = dtg.max();
        let wn = self.weight_norm();
        // The leak coefficient dt g zeta ||s|| must itself be finite: 1 - inf times a zero
        // weight would be NaN even though the growth bound (which multiplies it by ||W||) is 0.
        let leak = (g_max * cfg.zeta) * ns;
        let growth = wn + leak * wn + g_max * nsb;
        let (network, w_norm) = if leak <= self.w_safe && growth.is_finite() && growth <= self.w_safe {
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
                        faults |= Faults::ANTI_WINDUP;
                    }
                }
            }
            let pass = if cfg.leak_to_prior { Pass::UpdateToward { a, b, c } } else { Pass::Update { a, b } };
            let (f_hat, n2) = network::pass_body(&x, &mut self.net, &mut self.phi, &pass, &self.leak, &act);
            // The passes see the awake rows only; sleeping weights are unchanged but count
            // toward the bound (step 13 scales them too).
            self.w_norm2 = n2 + self.asleep_n2;
            let norm = T::sqrt_fast(self.w_norm2);
            // A computed norm a few ulps below w_max can hide an exact one above it: the
            // bound acts from 4 eps below, and scales to 8 eps below.
            if norm > cfg.w_max * (T::one() - T::of(4.0) * T::EPS) {
                // Scale a hair below w_max so that round-off never leaves ||W|| above it.
                let k = cfg.w_max / norm * (T::one() - T::of(8.0) * T::EPS);
                network::scale_weights(&mut self.net.weights, k);
                self.w_norm2 = network::frobenius2(&self.net.weights);
                self.asleep_n2 = self.sleeping_norm2();
                faults |= Faults::WEIGHT_BOUND;
            }
            (f_hat, self.weight_norm())
        } else {
            faults |= Faults::ADAPTATION_HELD;
            (network::pass_body(&x, &mut self.net, &mut self.phi, &Pass::Output, &self.leak, &act).0, wn)
        };

        let mut tau = network + feedback + robust;
        if cfg.pd.is_some() {
            tau += pd;
        }
        // Compensated sum (Kahan): `elapsed_c` holds what the last additions rounded off.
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
        let mut w_norm = w_norm;
        let (dormancy, divergence) = (cfg.dormancy, cfg.divergence);
        if let Some(d) = dormancy {
            if self.dormancy_step(&d, &x, ns) {
                w_norm = self.weight_norm();
            }
        }
        if let Some(d) = divergence {
            if ns > d.s_bound {
                self.diverging += dt;
                // Trips at the step whose end is nearest the window: a plain `>=` on the
                // running sum of dt trips a step late whenever round-off leaves it just short.
                if self.diverging + dt * T::of(0.5) >= d.window {
                    // Acts from the next step on: this step's wrench is already computed.
                    self.reset_to_prior();
                    w_norm = self.weight_norm();
                    faults |= Faults::PRIOR_RESET;
                }
            } else {
                self.diverging = T::zero();
            }
        }
        Output { tau, network, feedback, robust, pd, e, de, s, s_b, w_norm, dt_used: dt, awake: self.awake, faults }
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
        let mut out = self.step(input, dt);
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

/// Dormancy bookkeeping (see [`Dormancy`] for the rules).
impl<T: Real, const K: usize> Controller<T, K> {
    /// Sum of squares of the sleeping rows' weights.
    fn sleeping_norm2(&self) -> T {
        let mut n2 = T::zero();
        for col in &self.net.weights.data.0 {
            for &w in col.get(self.awake..).unwrap_or(&[]) {
                n2 += w * w;
            }
        }
        n2
    }

    /// Exchanges rows `i` and `j` of everything kept per neuron. Rows outside `0..K`
    /// (which no caller passes) change nothing.
    fn swap_slots(&mut self, i: usize, j: usize) {
        if i == j || i >= K || j >= K {
            return;
        }
        self.net.swap_rows(i, j);
        self.prior.swap_rows(i, j);
        network::swap_rows(&mut self.leak, i, j);
        network::swap_rows(&mut self.phi, i, j);
        network::swap_rows(&mut self.stamp, i, j);
        self.used.swap(i, j);
        self.ids.swap(i, j);
        for r in [i, j] {
            if let Some(slot) = self.rows.get_mut(self.ids[r] as usize) {
                *slot = r as u32;
            }
        }
    }

    /// The first sleeping neuron among the `budget` ids from `from` on (cyclically), and
    /// how many awake ones were passed over before it (`rows[id] >= awake` is asleep).
    /// The first few ids one by one (usually most neurons sleep), then sixteen at a time
    /// without branches, so that passing over many awake ones costs little too.
    fn next_asleep(&self, from: usize, budget: usize) -> Option<(usize, usize)> {
        const FIRST: usize = 4;
        const CHUNK: usize = 16;
        let awake = self.awake as u32;
        let (mut id, mut skipped) = (from, 0);
        while skipped < budget.min(FIRST) {
            if self.rows.get(id).is_some_and(|&r| r >= awake) {
                return Some((id, skipped));
            }
            id = if id + 1 == K { 0 } else { id + 1 };
            skipped += 1;
        }
        while skipped < budget {
            let end = (id + (budget - skipped)).min(K);
            let start = id;
            while id < end {
                let n = (end - id).min(CHUNK);
                let rows = self.rows.get(id..id + n).unwrap_or(&[]);
                let mask = rows.iter().enumerate().fold(0u32, |m, (l, &r)| m | (((r >= awake) as u32) << l));
                if mask != 0 {
                    let l = mask.trailing_zeros() as usize;
                    return Some((id + l, skipped + (id - start) + l));
                }
                id += n;
            }
            skipped += end - start;
            id = 0;
        }
        None
    }

    /// Rebuilds `rows` from `ids`, and the count of never-used slots from `used`.
    fn rebuild_pool_maps(&mut self) {
        for (r, &id) in self.ids.iter().enumerate() {
            if let Some(slot) = self.rows.get_mut(id as usize) {
                *slot = r as u32;
            }
        }
        self.never_used = self.used.iter().filter(|&&u| !u).count();
    }

    /// `d^2 / (2 sigma^2)` of row `i` from the scaled input `x`; infinite (never near) for
    /// a row outside `0..K`, which no caller passes.
    fn z(&self, i: usize, x: &[T; INPUTS]) -> T {
        if i >= K {
            return T::of(f64::INFINITY);
        }
        let mut d2 = T::zero();
        for (col, &xk) in self.net.centres.data.0.iter().zip(x) {
            let d = xk - col[i];
            d2 += d * d;
        }
        d2 * self.net.inv_two_sigma2.data.0[0][i]
    }

    /// Moves sleeping row `i` to the end of the awake prefix. Nothing when all are awake
    /// or `i` is not a row (no caller does either).
    fn wake(&mut self, i: usize) {
        let a = self.awake;
        if a >= K || i >= K {
            return;
        }
        self.swap_slots(i, a);
        self.stamp.data.0[0][a] = self.elapsed;
        self.awake += 1;
    }

    /// Moves awake row `i` past the end of the awake prefix. Nothing when none is awake or
    /// `i` is not a row (no caller does either).
    fn sleep(&mut self, i: usize) {
        let Some(a) = self.awake.checked_sub(1) else { return };
        if a >= K || i >= K {
            return;
        }
        self.awake = a;
        self.swap_slots(i, a);
        self.phi.data.0[0][a] = T::zero();
        self.stamp.data.0[0][a] = self.elapsed;
    }

    /// Rules 2-4 of [`Dormancy`] after an accepted step. Returns whether any neuron moved
    /// or was placed (the cached norms are then refreshed).
    fn dormancy_step(&mut self, d: &Dormancy<T>, x: &[T; INPUTS], ns: T) -> bool {
        let thr = d.activation_threshold;
        let now = self.elapsed;
        let near = |p: T| p > T::zero() && p >= thr;
        // Rule 1's bookkeeping in one branch-free pass over the awake rows: stamps of the
        // near ones and `used` (which only matters while some slot is unused), whether a
        // far one is due to sleep, whether any responds above the novelty threshold.
        let track = self.never_used > 0;
        let limits = [thr, now, d.sleep_after, d.novelty_threshold];
        let scan = network::scan(&self.phi, &mut self.stamp, &mut self.used, self.awake, limits, track);
        self.never_used = self.never_used.saturating_sub(scan.fresh);
        let mut moved = false;
        // Rule 2, from the end so that a swap never skips a row; only when some far row
        // is due. A zero threshold means nothing is ever far, so nothing sleeps.
        if thr > T::zero() && scan.due && self.awake > self.pinned {
            if self.awake == K {
                self.rebuild_pool_maps();
            }
            let mut i = self.awake;
            while i > self.pinned {
                i -= 1;
                let (Some(&p), Some(&stamp)) = (self.phi.as_slice().get(i), self.stamp.as_slice().get(i)) else {
                    continue;
                };
                if !near(p) && now - stamp >= d.sleep_after {
                    self.sleep(i);
                    moved = true;
                }
            }
        }
        // Rule 3: the next `wake_checks` sleeping neurons in the cyclic order of their ids
        // (an order that waking and sleeping do not disturb, unlike the rows'), passing
        // over at most `K` ids.
        if self.awake < K && d.wake_checks > 0 {
            let mut id = self.wake_cursor % K;
            let (mut tested, mut budget) = (0, K);
            while tested < d.wake_checks && budget > 0 {
                let Some((found, skipped)) = self.next_asleep(id, budget) else {
                    id = (id + budget) % K;
                    break;
                };
                budget -= skipped + 1;
                tested += 1;
                let r = self.rows.get(found).map_or(K, |&r| r as usize);
                if self.z(r, x) <= self.cutoff {
                    self.wake(r);
                    moved = true;
                }
                id = if found + 1 == K { 0 } else { found + 1 };
            }
            self.wake_cursor = id;
        }
        // Rule 4.
        if d.novelty_threshold > T::zero() && !scan.responds && ns >= d.s_floor {
            moved |= self.novelty(d, x);
        }
        if moved {
            self.asleep_n2 = self.sleeping_norm2();
            self.w_norm2 = network::frobenius2(&self.net.weights);
        }
        moved
    }

    /// Wakes the nearest sleeping neuron within reach, or places a slot at `x`.
    fn novelty(&mut self, d: &Dormancy<T>, x: &[T; INPUTS]) -> bool {
        let mut best: Option<(T, usize)> = None;
        for i in self.awake..K {
            let z = self.z(i, x);
            if z <= self.cutoff && best.is_none_or(|(bz, _)| z < bz) {
                best = Some((z, i));
            }
        }
        if let Some((_, i)) = best {
            self.wake(i);
            return true;
        }
        // A never-used slot first (asleep before awake), else the longest-idle sleeping one.
        let mut slot = None;
        if self.never_used > 0 {
            let never = |c: &Self, lo: usize, hi: usize| (lo..hi).find(|&i| c.used.get(i) == Some(&false));
            slot = never(self, self.awake, K).or_else(|| never(self, self.pinned, self.awake));
            if slot.is_none() {
                self.never_used = 0;
            }
        }
        if slot.is_none() {
            let stamp = self.stamp.as_slice();
            for (i, &si) in stamp.iter().enumerate().skip(self.awake) {
                if slot.is_none_or(|j: usize| stamp.get(j).is_some_and(|&sj| si < sj)) {
                    slot = Some(i);
                }
            }
        }
        let Some(slot) = slot.filter(|&s| s < K) else {
            return false;
        };
        // Width from the distance to the nearest other centre (scaled input units).
        let mut nearest = T::MAX;
        for i in (0..K).filter(|&i| i != slot) {
            let mut d2 = T::zero();
            for (k, &xk) in x.iter().enumerate() {
                let dd = xk - self.net.centres[(i, k)];
                d2 += dd * dd;
            }
            nearest = nearest.min(d2);
        }
        let sigma = if nearest < T::MAX { d.width_factor * T::sqrt_fast(nearest) } else { d.max_width };
        let sigma = sigma.max(d.min_width).min(d.max_width);
        let Ok(inv) = network::check_width(sigma) else { return false };
        for (k, &xk) in x.iter().enumerate() {
            self.net.centres[(slot, k)] = xk;
        }
        self.net.widths[slot] = sigma;
        self.net.inv_two_sigma2[slot] = inv;
        for j in 0..3 {
            self.net.weights[(slot, j)] = T::zero();
            self.leak[(slot, j)] = T::zero();
        }
        if !self.used[slot] {
            self.never_used = self.never_used.saturating_sub(1);
        }
        self.used[slot] = true;
        if slot >= self.awake {
            self.wake(slot);
        } else {
            self.stamp[slot] = self.elapsed;
        }
        true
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

/// Euclidean norm of a 3-vector that neither underflows nor overflows: the plain sum of
/// squares when it is comfortably normal, a rescaled one otherwise (tiny `s_b` must still
/// give a unit direction for the robust term).
#[inline]
fn norm3<T: Real>(v: &Vector3<T>) -> T {
    let n2 = v.norm_squared();
    if n2 >= T::MIN_POSITIVE / T::EPS && n2 <= T::MAX {
        return T::sqrt_fast(n2);
    }
    let m = v.amax();
    if m == T::zero() || !m.is_finite() {
        return m;
    }
    m * T::sqrt_fast((v / m).norm_squared())
}

/// Wraps an angle to (-pi, pi]: `atan2(sin a, cos a)`. Inside the interval that is `a`
/// itself up to round-off, so `a` is returned unchanged there (and no transcendental runs).
#[inline]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let pi = T::pi();
    if a > -pi && a <= pi {
        a
    } else {
        let (s, c) = a.sin_cos_libm();
        let r = s.atan2_libm(c);
        // atan2 returns -pi for sin = -0: the interval is closed at +pi.
        if r <= -pi { pi } else { r }
    }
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
                let t = k as f64 * 0.01;
                let v3 = |x: f64, y: f64, z: f64| Vector3::new(T::of(x), T::of(y), T::of(z));
                let input = Input {
                    q: v3(0.3 * t.sin(), 0.1 * t, 0.2 * (0.7 * t).cos()),
                    v: v3(0.3 * t.cos(), 0.1, -0.14 * (0.7 * t).sin()),
                    q_d: v3(t.sin(), 0.2 * t, 0.0),
                    dq_d: v3(t.cos(), 0.2, 0.0),
                    ddq_d: v3(-t.sin(), 0.0, 0.0),
                };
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
