//! The `step_sequence` target: a config tweak and a sequence of steps, decoded with
//! `arbitrary`.
//!
//! Every scalar is a [`Val`]: small decimals, numbers across the decades, raw bit
//! patterns (any NaN, infinities, subnormals) and a list of specials. Configs that
//! `Controller::new` refuses end the case. Actions between steps: a step repeated up to
//! 32 times (so that clocks, fades, windows and sleep timers are reached), `reset`,
//! `reset_to_prior`, and a save/load round trip into a fresh controller of the same
//! config, which then steps alongside and must agree bit for bit (dormancy included:
//! format version 2 carries its bookkeeping).

use arbitrary::Arbitrary;
use omr_core::nalgebra::{SVector, Vector3};
use omr_core::{Config, Divergence, Dormancy, DtPolicy, PdAssist, Real};

use omr_testkit::{SeqAction, SeqStep, run_step_sequence};

/// A scalar as the fuzzer sees it.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Val {
    /// `n / 100`.
    Small(i16),
    /// `u / 65535`, in `[0, 1]`.
    Unit(u16),
    /// `m * 10^e`.
    Decades(i8, i8),
    /// Any f64 bit pattern.
    Bits(u64),
    /// One of [`SPECIALS`].
    Special(u8),
}

/// Values at the edges of both scalar types.
pub const SPECIALS: [f64; 20] = [
    0.0,
    -0.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    -f64::MAX,
    f64::MIN_POSITIVE,
    5e-324,
    1e-300,
    1e300,
    f32::MAX as f64,
    f32::MIN_POSITIVE as f64,
    1e-45,
    3.5e38,
    1e38,
    1.0,
    -1.0,
    1e-3,
    0.05,
];

impl Val {
    pub fn f64(self) -> f64 {
        match self {
            Val::Small(n) => f64::from(n) / 100.0,
            Val::Unit(u) => f64::from(u) / 65535.0,
            Val::Decades(m, e) => f64::from(m) * 10f64.powi(i32::from(e)),
            Val::Bits(b) => f64::from_bits(b),
            Val::Special(s) => SPECIALS[usize::from(s) % SPECIALS.len()],
        }
    }

    pub fn t<T: Real>(self) -> T {
        T::of(self.f64())
    }
}

/// PD assist gains and fade: `kp`, `kv`, `fade`.
pub type PdTweak = ([Val; 3], [Val; 3], Val);

/// Which config fields change from the base, and to what (`None`: the base's value).
#[derive(Arbitrary, Debug)]
pub struct Tweak {
    pub improved: bool,
    /// Use the magnitudes of the values (most fields must be `>= 0`, so a case with
    /// any negative value would mostly be a refused config).
    pub magnitudes: bool,
    pub kd: Option<[Val; 3]>,
    pub lam: Option<[Val; 3]>,
    pub gamma: Option<[Val; 3]>,
    pub zeta: Option<Val>,
    pub eps_n: Option<Val>,
    pub d_b: Option<Val>,
    pub boundary_layer: Option<Val>,
    pub w_max: Option<Val>,
    pub input_scale: Option<[Val; 12]>,
    pub width: Option<Val>,
    pub center_range: Option<Val>,
    pub seed: u64,
    pub dt_max: Option<Val>,
    pub refuse: bool,
    pub leak_to_prior: Option<bool>,
    pub pd: Option<Option<PdTweak>>,
    pub divergence: Option<Option<(Val, Val)>>,
    pub dormancy: Option<(Val, Val, u8, Val, Val)>,
}

impl Tweak {
    fn x<T: Real>(&self, v: Val) -> T {
        T::of(if self.magnitudes { v.f64().abs() } else { v.f64() })
    }

    fn x3<T: Real>(&self, v: &[Val; 3]) -> Vector3<T> {
        Vector3::new(self.x(v[0]), self.x(v[1]), self.x(v[2]))
    }

    pub fn config<T: Real>(&self) -> Config<T> {
        let mut c = if self.improved { Config::improved() } else { Config::paper() };
        let set3 = |dst: &mut Vector3<T>, v: &Option<[Val; 3]>| {
            if let Some(v) = v {
                *dst = self.x3(v);
            }
        };
        let set = |dst: &mut T, v: &Option<Val>| {
            if let Some(v) = v {
                *dst = self.x(*v);
            }
        };
        set3(&mut c.kd, &self.kd);
        set3(&mut c.lam, &self.lam);
        set3(&mut c.gamma, &self.gamma);
        set(&mut c.zeta, &self.zeta);
        set(&mut c.eps_n, &self.eps_n);
        set(&mut c.d_b, &self.d_b);
        set(&mut c.boundary_layer, &self.boundary_layer);
        set(&mut c.w_max, &self.w_max);
        if let Some(s) = &self.input_scale {
            c.input_scale = SVector::from_fn(|i, _| self.x(s[i]));
        }
        set(&mut c.width, &self.width);
        set(&mut c.center_range, &self.center_range);
        c.seed = self.seed;
        set(&mut c.dt_max, &self.dt_max);
        c.dt_policy = if self.refuse { DtPolicy::Refuse } else { DtPolicy::Clamp };
        if let Some(l) = self.leak_to_prior {
            c.leak_to_prior = l;
        }
        if let Some(pd) = &self.pd {
            c.pd = pd.as_ref().map(|(kp, kv, fade)| PdAssist { kp: self.x3(kp), kv: self.x3(kv), fade: self.x(*fade) });
        }
        if let Some(d) = &self.divergence {
            c.divergence = d.map(|(s_bound, window)| Divergence { s_bound: self.x(s_bound), window: self.x(window) });
        }
        if let Some((threshold, sleep_after, wake_checks, novelty, s_floor)) = self.dormancy {
            c.dormancy = Some(Dormancy {
                activation_threshold: self.x(threshold),
                sleep_after: self.x(sleep_after),
                wake_checks: usize::from(wake_checks % 32),
                novelty_threshold: self.x(novelty),
                s_floor: self.x(s_floor),
                ..Dormancy::default()
            });
        }
        c
    }
}

/// What happens before a step.
#[derive(Arbitrary, Debug, Clone, Copy)]
pub enum Action {
    Step,
    /// The step `1 + n % 32` times.
    Repeat(u8),
    Reset,
    ResetToPrior,
    /// Save, load into a fresh controller of the same config, then step.
    SaveLoad,
}

#[derive(Arbitrary, Debug)]
pub struct Step {
    pub input: [Val; 15],
    pub dt: Val,
    pub action: Action,
}

#[derive(Arbitrary, Debug)]
pub struct Case {
    pub f64: bool,
    /// K = 9 (a tail block narrower than the lanes) instead of 25.
    pub small: bool,
    pub tweak: Tweak,
    pub steps: Vec<Step>,
}

/// Steps per case at most (repeats included), to keep executions fast.
pub const MAX_STEPS: usize = 400;

/// One fuzz case.
pub fn run(case: &Case) {
    match (case.f64, case.small) {
        (false, false) => run_on::<f32, 25>(case),
        (false, true) => run_on::<f32, 9>(case),
        (true, false) => run_on::<f64, 25>(case),
        (true, true) => run_on::<f64, 9>(case),
    }
}

fn run_on<T: Real, const K: usize>(case: &Case) {
    let steps: Vec<SeqStep<T>> = case
        .steps
        .iter()
        .map(|st| SeqStep {
            input: core::array::from_fn(|k| st.input[k].t()),
            dt: st.dt.t(),
            action: match st.action {
                Action::Step => SeqAction::Step,
                Action::Repeat(n) => SeqAction::Repeat(1 + usize::from(n % 32)),
                Action::Reset => SeqAction::Reset,
                Action::ResetToPrior => SeqAction::ResetToPrior,
                Action::SaveLoad => SeqAction::SaveLoad,
            },
        })
        .collect();
    if let Err(e) = run_step_sequence::<T, K>(case.tweak.config::<T>(), &steps, MAX_STEPS) {
        panic!("{e}");
    }
}
