//! The `load` target: arbitrary bytes into `Controller::load`.
//!
//! The first byte selects what the rest means: bit 0 the scalar (`f32` / `f64`), bit 1
//! whether the trailing CRC is recomputed (so that the contents checks behind it are
//! reached), bit 2 raw bytes versus a patch of a valid saved state. A patch is a length
//! change (first byte, as `i8`, when within +-15) and then edits of four bytes each:
//! a `u16` offset, a value and an operation (xor a byte, set a byte, or write a special
//! scalar such as NaN, infinity, 0, -1, the smallest normal or the largest finite value
//! at a scalar boundary of the payload).

use std::sync::OnceLock;

use omr_core::nalgebra::SVector;
use omr_core::{Config, Controller, Divergence, Input, PdAssist, Real};

use crate::{Lcg, check_output, fix_crc, frobenius, output_bits, snapshot};

/// The neuron count of the targets.
pub const K: usize = 25;
/// The templates' weight bound: finite, so that crafted weights can exceed it.
pub const W_MAX: f64 = 50.0;

/// A stepped controller (a prior, random widths, PD assist, a running divergence timer)
/// and its saved bytes.
pub struct Template<T: Real> {
    pub ctrl: Controller<T, K>,
    pub bytes: Vec<u8>,
}

impl<T: Real> std::fmt::Debug for Template<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Template").field("bytes", &self.bytes.len()).finish_non_exhaustive()
    }
}

pub fn config<T: Real>() -> Config<T> {
    let t = T::of;
    Config {
        w_max: t(W_MAX),
        leak_to_prior: true,
        pd: Some(PdAssist { fade: t(100.0), ..PdAssist::default() }),
        divergence: Some(Divergence { s_bound: t(0.05), window: t(1e6) }),
        ..Config::paper()
    }
}

fn input<T: Real>(rng: &mut Lcg) -> Input<T> {
    let mut v = || omr_core::nalgebra::Vector3::new(T::of(rng.unit()), T::of(rng.unit()), T::of(rng.unit()));
    Input { q: v(), v: v(), q_d: v(), dq_d: v(), ddq_d: v() }
}

fn build<T: Real>() -> Template<T> {
    let mut rng = Lcg(7);
    let mut a = Controller::<T, K>::new(config()).expect("valid config");
    for _ in 0..50 {
        a.step(&input(&mut rng), T::of(0.001));
    }
    let mut ctrl = Controller::from_prior(config(), a.network().clone()).expect("prior within w_max");
    ctrl.set_widths(&SVector::from_fn(|_, _| T::of(1.25 + 0.75 * rng.unit()))).expect("valid widths");
    for _ in 0..200 {
        ctrl.step(&input(&mut rng), T::of(0.001));
    }
    let bytes = snapshot(&ctrl).0;
    Template { ctrl, bytes }
}

pub fn template_f32() -> &'static Template<f32> {
    static T: OnceLock<Template<f32>> = OnceLock::new();
    T.get_or_init(build)
}

pub fn template_f64() -> &'static Template<f64> {
    static T: OnceLock<Template<f64>> = OnceLock::new();
    T.get_or_init(build)
}

const SPECIALS: [f64; 10] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, -1.0, 1e-30, 1e30, -1e-3, 1e3];

/// `base` with the patch in `rest` applied (see the module docs).
pub fn patch<T: Real>(base: &[u8], rest: &[u8]) -> Vec<u8> {
    let mut buf = base.to_vec();
    let Some((&d, edits)) = rest.split_first() else { return buf };
    let d = d as i8;
    if d.unsigned_abs() < 16 {
        buf.resize((base.len() as isize + d as isize).max(0) as usize, 0);
    }
    if buf.is_empty() {
        return buf;
    }
    let b = T::BYTES;
    for e in edits.chunks_exact(4) {
        let at = usize::from(u16::from_le_bytes([e[0], e[1]])) % buf.len();
        match e[3] % 3 {
            0 => buf[at] ^= e[2],
            1 => buf[at] = e[2],
            _ => {
                // Aligned to a scalar of the payload, which starts at byte 16.
                let at = 16 + at.saturating_sub(16) / b * b;
                let x = match e[2] {
                    0..=9 => T::of(SPECIALS[usize::from(e[2])]),
                    10 => T::MIN_POSITIVE,
                    11 => T::MAX,
                    12 => -T::MAX,
                    v => T::of(f64::from(v) - 128.0),
                };
                if let Some(dst) = buf.get_mut(at..) {
                    x.write_le(dst);
                }
            }
        }
    }
    buf
}

/// One fuzz input (see the module docs).
pub fn run(data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else { return };
    if mode & 1 == 0 { run_on(template_f32(), mode, rest) } else { run_on(template_f64(), mode, rest) }
}

fn run_on<T: Real>(tpl: &Template<T>, mode: u8, rest: &[u8]) {
    let mut buf = if mode & 4 == 0 { rest.to_vec() } else { patch::<T>(&tpl.bytes, rest) };
    if mode & 2 != 0 {
        fix_crc(&mut buf);
    }
    let mut c = tpl.ctrl.clone();
    let before = snapshot(&c);
    let mut input = Input::<T>::zeros();
    input.q_d[0] = T::of(0.1);
    input.dq_d[1] = T::of(0.2);
    match c.load(&buf) {
        Err(e) => {
            assert!(!e.to_string().is_empty());
            assert!(snapshot(&c) == before, "a refused load ({e:?}) changed the state");
            let (a, b) = (c.step(&input, T::of(0.001)), tpl.ctrl.clone().step(&input, T::of(0.001)));
            assert_eq!(output_bits(&a), output_bits(&b), "a refused load ({e:?}) changed the next step");
        }
        Ok(()) => {
            assert!(snapshot(&c).0 == buf, "an accepted state must save back to the same bytes");
            let finite = |xs: &[T]| xs.iter().all(|x| x.is_finite());
            assert!(finite(c.weights().as_slice()) && finite(c.centers().as_slice()) && finite(c.widths().as_slice()));
            assert!(c.widths().iter().all(|&s| s > T::zero()));
            assert!(c.elapsed().is_finite() && c.elapsed() >= T::zero());
            for w in [c.weights(), c.prior().weights()] {
                let n = frobenius(w);
                assert!(n <= W_MAX, "loaded ||W||_F = {n:e} > w_max");
            }
            for i in 0..5 {
                let o = c.step(&input, T::of(0.001));
                check_output(&o, &|| format!("step {i} after an accepted load"));
                assert!(frobenius(c.weights()) <= W_MAX);
            }
        }
    }
}
