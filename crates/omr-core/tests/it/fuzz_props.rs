//! The two fuzz targets of `fuzz/` (cargo-fuzz, nightly) as proptest properties, small
//! enough for the normal suite:
//!
//! - **load**: a valid saved state with random edits (bytes xored or set, special scalars
//!   such as NaN, infinities, 0, -1, the smallest normal and the largest finite value
//!   written at scalar boundaries), a length change, with or without a recomputed CRC;
//!   and plain random bytes. `load` never panics; a refused load leaves the controller
//!   bit-identical (the saved bytes, everything the public API shows, the output of a
//!   following step); an accepted one saves back to exactly the same bytes, is finite and
//!   within `w_max`, and steps finite.
//! - **step sequences**: a config tweak (any field, from values that include NaN,
//!   infinities, huge and tiny numbers; configs `new` refuses end the case) and a
//!   sequence of inputs and `dt` from the same values, with repeats, resets and save/load
//!   round trips. `step` never panics, every output is finite, `||W||_F <= w_max` (an
//!   exact norm computed here), a refused step returns zero and changes nothing, every
//!   state reached saves and loads back, and the loaded copy (dormancy, its bookkeeping
//!   and the rest of the state included since format version 2) steps bit-identically.
//!
//! `FUZZ_PROPS_CASES=N` runs `N` cases per property instead of the few hundred here.
//! Three bugs these properties found are fixed and kept as regressions:
//! `regression_leak_overflow.rs`, `regression_clock_overflow.rs` and
//! `regression_weight_bound_rounding.rs`.

use crate::common;

use common::{frobenius, output_bits};
use omr_core::nalgebra::{SVector, Vector3};
use omr_core::{Config, Controller, Divergence, Dormancy, DtPolicy, Input, PdAssist, Real};
use omr_testkit::{SeqAction, SeqStep, all_finite, fix_crc, run_step_sequence, snapshot};
use proptest::prelude::*;

const K: usize = 25;
const W_MAX: f64 = 50.0;

// ---------------------------------------------------------------------------------------
// Shared.

/// Cases per property: `default`, or `FUZZ_PROPS_CASES` for a longer hunt.
fn cases(default: u32) -> u32 {
    std::env::var("FUZZ_PROPS_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

/// Scalars as the fuzz target draws them: ordinary decimals, numbers across the decades,
/// any f64 (NaN, infinities, subnormals included) and edge values of both types.
fn val() -> impl Strategy<Value = f64> {
    const SPECIALS: [f64; 16] = [
        0.0,
        -0.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MAX,
        -f64::MAX,
        f64::MIN_POSITIVE,
        5e-324,
        1e300,
        f32::MAX as f64,
        f32::MIN_POSITIVE as f64,
        3.5e38,
        1.0,
        1e-3,
        0.05,
    ];
    prop_oneof![
        4 => -5.0..5.0f64,
        2 => (-9i32..10, -40i32..40).prop_map(|(m, e)| f64::from(m) * 10f64.powi(e)),
        1 => any::<f64>(),
        2 => (0..SPECIALS.len()).prop_map(|i| SPECIALS[i]),
    ]
}

/// Config values: mostly magnitudes (most fields must be `>= 0`), sometimes anything.
fn cfg_val() -> impl Strategy<Value = f64> {
    prop_oneof![6 => val().prop_map(f64::abs), 1 => val()]
}

// ---------------------------------------------------------------------------------------
// load.

fn template<T: Real>() -> (Controller<T, K>, Vec<u8>) {
    let t = T::of;
    let cfg = Config {
        w_max: t(W_MAX),
        leak_to_prior: true,
        pd: Some(PdAssist { fade: t(100.0), ..PdAssist::default() }),
        divergence: Some(Divergence { s_bound: t(0.05), window: t(1e6) }),
        ..Config::paper()
    };
    let mut rng = common::Rng::new(5);
    let mut input = || {
        let r: common::Raw = [rng.vec3(1.0), rng.vec3(1.0), rng.vec3(1.0), rng.vec3(1.0), rng.vec3(1.0)];
        common::input_of::<T>(&r)
    };
    let mut a = Controller::<T, K>::new(cfg).unwrap();
    for _ in 0..50 {
        a.step(&input(), t(0.001));
    }
    let mut c = Controller::from_prior(cfg, a.network().clone()).unwrap();
    c.set_widths(&SVector::from_fn(|i, _| t(0.6 + 0.05 * i as f64))).unwrap();
    for _ in 0..150 {
        c.step(&input(), t(0.001));
    }
    let bytes = snapshot(&c).0;
    (c, bytes)
}

#[derive(Debug, Clone)]
enum Edit {
    Xor(usize, u8),
    Set(usize, u8),
    /// A scalar at the `n`th scalar boundary of the payload.
    Scalar(usize, f64),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        1 => (any::<usize>(), 1..=255u8).prop_map(|(a, v)| Edit::Xor(a, v)),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(a, v)| Edit::Set(a, v)),
        2 => (any::<usize>(), val()).prop_map(|(a, v)| Edit::Scalar(a, v)),
    ]
}

fn apply<T: Real>(base: &[u8], edits: &[Edit], delta: i8) -> Vec<u8> {
    let mut b = base.to_vec();
    b.resize((base.len() as isize + delta as isize).max(0) as usize, 0);
    if b.is_empty() {
        return b;
    }
    for e in edits {
        match *e {
            Edit::Xor(a, v) => {
                let n = b.len();
                b[a % n] ^= v;
            }
            Edit::Set(a, v) => {
                let n = b.len();
                b[a % n] = v;
            }
            Edit::Scalar(a, v) => {
                let slots = b.len().saturating_sub(16) / T::BYTES;
                if slots > 0 {
                    let at = 16 + (a % slots) * T::BYTES;
                    T::of(v).write_le(&mut b[at..]);
                }
            }
        }
    }
    b
}

fn check_load<T: Real>(tpl: &(Controller<T, K>, Vec<u8>), buf: &[u8]) -> Result<bool, TestCaseError> {
    let mut c = tpl.0.clone();
    let before = snapshot(&c);
    let mut input = Input::<T>::zeros();
    input.q_d[0] = T::of(0.1);
    input.dq_d[1] = T::of(0.2);
    match c.load(buf) {
        Err(e) => {
            prop_assert!(snapshot(&c) == before, "a refused load ({e:?}) changed the state");
            let (a, b) = (c.step(&input, T::of(0.001)), tpl.0.clone().step(&input, T::of(0.001)));
            prop_assert_eq!(output_bits(&a), output_bits(&b), "a refused load ({:?}) changed the next step", e);
            Ok(false)
        }
        Ok(()) => {
            prop_assert!(snapshot(&c).0 == buf, "an accepted state must save back to the same bytes");
            let finite = |xs: &[T]| xs.iter().all(|x| x.is_finite());
            prop_assert!(finite(c.weights().as_slice()) && finite(c.centers().as_slice()));
            prop_assert!(c.widths().iter().all(|&s| s.is_finite() && s > T::zero()));
            prop_assert!(frobenius(c.weights()) <= W_MAX && frobenius(c.prior().weights()) <= W_MAX);
            for _ in 0..3 {
                let o = c.step(&input, T::of(0.001));
                prop_assert!(all_finite(&o), "{:?}", o);
                prop_assert!(frobenius(c.weights()) <= W_MAX);
            }
            Ok(true)
        }
    }
}

/// An edited copy of the template's bytes, the CRC repaired or not.
fn load_edited<T: Real>(
    tpl: &(Controller<T, K>, Vec<u8>),
    edits: &[Edit],
    delta: i8,
    fix: bool,
) -> Result<(), TestCaseError> {
    let mut b = apply::<T>(&tpl.1, edits, delta);
    if fix {
        fix_crc(&mut b);
    }
    let accepted = check_load(tpl, &b)?;
    // With its old CRC, only an unchanged buffer loads.
    if accepted && !fix {
        prop_assert!(b == tpl.1, "an edited buffer with its old CRC was accepted");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(200), ..ProptestConfig::default() })]

    #[test]
    fn load_edited_states(
        f64_: bool,
        edits in prop::collection::vec(edit(), 0..4),
        delta in prop_oneof![4 => Just(0i8), 1 => -9i8..9],
        fix in any::<bool>(),
    ) {
        if f64_ { load_edited::<f64>(&template(), &edits, delta, fix)?; } else { load_edited::<f32>(&template(), &edits, delta, fix)?; }
    }

    #[test]
    fn load_random_bytes(f64_: bool, bytes in prop::collection::vec(any::<u8>(), 0..64), magic: bool, fix: bool) {
        let mut b = bytes;
        if magic && b.len() >= 4 {
            b[..4].copy_from_slice(b"OMRS");
        }
        if fix { fix_crc(&mut b); }
        if f64_ { check_load(&template::<f64>(), &b)?; } else { check_load(&template::<f32>(), &b)?; }
    }
}

// ---------------------------------------------------------------------------------------
// Step sequences.

/// Config fields to change, each `None` for the base's value.
#[derive(Debug, Clone)]
struct Tweak {
    improved: bool,
    gains: [Option<f64>; 9],
    scalars: [Option<f64>; 7],
    input_scale: Option<f64>,
    refuse: bool,
    pd: Option<[f64; 3]>,
    divergence: Option<[f64; 2]>,
    dormancy: Option<[f64; 3]>,
}

fn tweak() -> impl Strategy<Value = Tweak> {
    let o = || prop::option::weighted(0.2, cfg_val());
    (
        any::<bool>(),
        prop::array::uniform9(o()),
        prop::array::uniform7(o()),
        o(),
        any::<bool>(),
        prop::option::weighted(0.3, prop::array::uniform3(cfg_val())),
        prop::option::weighted(0.3, prop::array::uniform2(cfg_val())),
        prop::option::weighted(0.3, prop::array::uniform3(cfg_val())),
    )
        .prop_map(|(improved, gains, scalars, input_scale, refuse, pd, divergence, dormancy)| Tweak {
            improved,
            gains,
            scalars,
            input_scale,
            refuse,
            pd,
            divergence,
            dormancy,
        })
}

impl Tweak {
    fn config<T: Real>(&self) -> Config<T> {
        let t = T::of;
        let mut c = if self.improved { Config::improved() } else { Config::paper() };
        for (i, g) in self.gains.iter().enumerate() {
            if let Some(g) = g {
                let v = match i / 3 {
                    0 => &mut c.kd,
                    1 => &mut c.lam,
                    _ => &mut c.gamma,
                };
                v[i % 3] = t(*g);
            }
        }
        let fields =
            [&mut c.zeta, &mut c.eps_n, &mut c.d_b, &mut c.boundary_layer, &mut c.w_max, &mut c.width, &mut c.dt_max];
        for (f, v) in fields.into_iter().zip(self.scalars) {
            if let Some(v) = v {
                *f = t(v);
            }
        }
        if let Some(s) = self.input_scale {
            c.input_scale[3] = t(s);
        }
        c.dt_policy = if self.refuse { DtPolicy::Refuse } else { DtPolicy::Clamp };
        if let Some([kp, kv, fade]) = self.pd {
            c.pd = Some(PdAssist { kp: Vector3::repeat(t(kp)), kv: Vector3::repeat(t(kv)), fade: t(fade) });
        }
        if let Some([s_bound, window]) = self.divergence {
            c.divergence = Some(Divergence { s_bound: t(s_bound), window: t(window) });
        }
        if let Some([threshold, sleep_after, novelty]) = self.dormancy {
            c.dormancy = Some(Dormancy {
                activation_threshold: t(threshold),
                sleep_after: t(sleep_after),
                novelty_threshold: t(novelty),
                ..Dormancy::default()
            });
        }
        c
    }
}

#[derive(Debug, Clone, Copy)]
enum Action {
    Step,
    Repeat(usize),
    Reset,
    ResetToPrior,
    SaveLoad,
}

fn action() -> impl Strategy<Value = Action> {
    prop_oneof![
        6 => Just(Action::Step),
        2 => (1usize..20).prop_map(Action::Repeat),
        1 => Just(Action::Reset),
        1 => Just(Action::ResetToPrior),
        2 => Just(Action::SaveLoad),
    ]
}

type StepCase = ([f64; 15], f64, Action);

/// Input entries: mostly ordinary, sometimes anything [`val`] makes.
fn input_val() -> impl Strategy<Value = f64> {
    prop_oneof![12 => -3.0..3.0f64, 1 => val()]
}

fn step_case() -> impl Strategy<Value = StepCase> {
    (prop::array::uniform15(input_val()), prop_oneof![3 => 0.0001..0.02f64, 1 => val()], action())
}

fn run_sequence<T: Real>(tw: &Tweak, steps: &[StepCase]) -> Result<(), TestCaseError> {
    let steps: Vec<SeqStep<T>> = steps
        .iter()
        .map(|(x, dt, action)| SeqStep {
            input: core::array::from_fn(|k| T::of(x[k])),
            dt: T::of(*dt),
            action: match *action {
                Action::Step => SeqAction::Step,
                Action::Repeat(n) => SeqAction::Repeat(n),
                Action::Reset => SeqAction::Reset,
                Action::ResetToPrior => SeqAction::ResetToPrior,
                Action::SaveLoad => SeqAction::SaveLoad,
            },
        })
        .collect();
    run_step_sequence::<T, K>(tw.config::<T>(), &steps, usize::MAX).map_err(TestCaseError::fail)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(256), ..ProptestConfig::default() })]

    #[test]
    fn step_sequences_f32(tw in tweak(), steps in prop::collection::vec(step_case(), 1..24)) {
        run_sequence::<f32>(&tw, &steps)?;
    }

    #[test]
    fn step_sequences_f64(tw in tweak(), steps in prop::collection::vec(step_case(), 1..24)) {
        run_sequence::<f64>(&tw, &steps)?;
    }
}
