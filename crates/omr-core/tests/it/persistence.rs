//! Persistence ([`omr_core::persist`]): `Controller::save` / `Controller::load`.
//!
//! - Round trip: a controller stepped a few hundred times on random inputs (random
//!   widths, a prior, PD assist and a running divergence timer included), saved and
//!   loaded into a fresh controller of the same config, then both step on: every output
//!   and the whole state stay bit-identical, and the loaded one saves the same bytes.
//! - The bytes are the documented format: header fields at their offsets, each section
//!   where the table puts it, and a CRC-32 that an independent bitwise implementation of
//!   the IEEE polynomial reproduces.
//! - Refusals, each with the error it should give and the state unchanged (the saved
//!   bytes, `phi`, `||W||` and the output of a following step, all bit-compared against
//!   a clone): every single-bit flip of a saved buffer (all bits, K = 25, f32 and f64),
//!   every shorter length, longer buffers, another K or scalar type, other header values,
//!   and crafted buffers with a valid CRC holding NaN or infinities, bad widths, negative
//!   times, weights above `w_max`, a `||W||^2` that is not the weights', dormancy
//!   bookkeeping that is not a valid pool (ids not a permutation, awake above K, a wake
//!   cursor out of range, flags other than 0 or 1), a saturated wrench stored with the
//!   flag off, sleeping neurons for a controller without dormancy; and version 1 buffers.
//! - The dormancy bookkeeping and the anti-windup memory round-trip (awake count, ids,
//!   the next steps bit-identical); the closed-loop resume is `persistence_resume.rs`.

use crate::common;

use common::{Rng, output_bits, state_bits};
use omr_core::nalgebra::{SMatrix, SVector};
use omr_core::{
    Config, Controller, Divergence, Dormancy, Faults, INPUTS, Input, PaperController, PdAssist, PersistError, Real,
    WheelLayout, persist,
};

// ---------------------------------------------------------------------------------------
// Helpers.

pub(crate) fn random_input<T: Real>(rng: &mut Rng, scale: f64) -> Input<T> {
    let r: common::Raw = [rng.vec3(scale), rng.vec3(scale), rng.vec3(scale), rng.vec3(scale), rng.vec3(scale)];
    common::input_of(&r)
}

/// A config that exercises every saved field: PD assist (the elapsed clock matters), a
/// divergence monitor whose timer runs but never trips, the leak toward the prior.
pub(crate) fn config<T: Real>(w_max: f64) -> Config<T> {
    let t = T::of;
    Config {
        w_max: t(w_max),
        leak_to_prior: true,
        pd: Some(PdAssist { fade: t(100.0), ..PdAssist::default() }),
        divergence: Some(Divergence { s_bound: t(0.05), window: t(1e6) }),
        seed: 11,
        ..Config::paper()
    }
}

/// A controller built from a prior (itself adapted), with random widths, stepped `steps`
/// times on random inputs, with an occasional refused step.
pub(crate) fn adapted<T: Real, const K: usize>(cfg: Config<T>, seed: u64, steps: usize) -> Controller<T, K> {
    let mut rng = Rng::new(seed);
    let mut a = Controller::<T, K>::new(Config { seed: seed ^ 0x55, ..cfg }).unwrap();
    a.set_widths(&SVector::from_fn(|_, _| T::of(rng.range(0.5, 2.0)))).unwrap();
    for _ in 0..50 {
        a.step(&random_input(&mut rng, 1.0), T::of(0.001));
    }
    let mut c = Controller::from_prior(cfg, a.network().clone()).unwrap();
    c.set_widths(&SVector::from_fn(|_, _| T::of(rng.range(0.5, 2.0)))).unwrap();
    for i in 0..steps {
        let dt = if i % 50 == 7 { T::of(f64::NAN) } else { T::of(rng.range(0.0005, 0.002)) };
        c.step(&random_input(&mut rng, 1.0), dt);
    }
    c
}

pub(crate) fn saved<T: Real, const K: usize>(c: &Controller<T, K>) -> Vec<u8> {
    let mut buf = vec![0u8; Controller::<T, K>::STATE_BYTES];
    let n = c.save(&mut buf).unwrap();
    assert_eq!(n, buf.len());
    buf
}

/// CRC-32 (IEEE 802.3, reflected, init and final xor all ones), bit by bit: an
/// implementation independent of the crate's.
pub(crate) fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// Rewrites the trailing CRC so that a crafted buffer passes the integrity check.
pub(crate) fn fix_crc(buf: &mut [u8]) {
    let n = buf.len() - 4;
    let crc = crc32(&buf[..n]);
    buf[n..].copy_from_slice(&crc.to_le_bytes());
}

/// Byte offsets of the sections, from the format table (version 3).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    pub(crate) b: usize,
    pub(crate) net_centers: usize,
    pub(crate) net_widths: usize,
    pub(crate) net_weights: usize,
    pub(crate) prior_centers: usize,
    pub(crate) prior_widths: usize,
    pub(crate) prior_weights: usize,
    pub(crate) elapsed: usize,
    pub(crate) elapsed_c: usize,
    pub(crate) diverging: usize,
    pub(crate) leak: usize,
    pub(crate) w_norm2: usize,
    pub(crate) sat_tau: usize,
    pub(crate) saturated: usize,
    pub(crate) awake: usize,
    pub(crate) cursor: usize,
    pub(crate) ids: usize,
    pub(crate) stamps: usize,
    pub(crate) used: usize,
    pub(crate) crc: usize,
}

pub(crate) fn layout<T: Real, const K: usize>() -> Layout {
    let b = T::BYTES;
    let net_centers = 16;
    let net_widths = net_centers + 12 * K * b;
    let net_weights = net_widths + K * b;
    let prior_centers = net_weights + 3 * K * b;
    let prior_widths = prior_centers + 12 * K * b;
    let prior_weights = prior_widths + K * b;
    let elapsed = prior_weights + 3 * K * b;
    let elapsed_c = elapsed + b;
    let diverging = elapsed_c + b;
    let leak = diverging + b;
    let w_norm2 = leak + 3 * K * b;
    let sat_tau = w_norm2 + b;
    let saturated = sat_tau + 3 * b;
    // The pool's section.
    let awake = saturated + 1;
    let cursor = awake + 4;
    let ids = cursor + 4;
    let stamps = ids + 4 * K;
    let used = stamps + K * b;
    let crc = used + K;
    assert_eq!(crc + 4, Controller::<T, K>::STATE_BYTES);
    Layout {
        b,
        net_centers,
        net_widths,
        net_weights,
        prior_centers,
        prior_widths,
        prior_weights,
        elapsed,
        elapsed_c,
        diverging,
        leak,
        stamps,
        w_norm2,
        sat_tau,
        ids,
        awake,
        cursor,
        used,
        saturated,
        crc,
    }
}

fn put<T: Real>(buf: &mut [u8], at: usize, x: T) {
    assert!(x.write_le(&mut buf[at..]));
}

fn get<T: Real>(buf: &[u8], at: usize) -> T {
    T::read_le(&buf[at..]).unwrap()
}

/// Everything readable through the public API, as bits: centers, widths, weights,
/// `phi` and `||W||` (`state_bits`), the prior's centers, widths and weights, `elapsed`,
/// the awake count and the neuron ids.
fn public_bits<T: Real, const K: usize>(c: &Controller<T, K>) -> Vec<u64> {
    let mut v = state_bits(c);
    let p = c.prior();
    let all = p.centers().iter().chain(p.widths().iter()).chain(p.weights().iter());
    v.extend(all.chain(core::iter::once(&c.elapsed())).map(|x| x.to_f64().to_bits()));
    v.push(c.awake() as u64);
    v.extend(c.neuron_ids().iter().map(|&i| u64::from(i)));
    v
}

/// What must not change on a refused load, captured once.
struct Snapshot<T: Real, const K: usize> {
    bytes: Vec<u8>,
    bits: Vec<u64>,
    twin: Controller<T, K>,
}

impl<T: Real, const K: usize> Snapshot<T, K> {
    fn of(c: &Controller<T, K>) -> Self {
        Self { bytes: saved(c), bits: public_bits(c), twin: c.clone() }
    }

    /// Everything the public API shows is bit-identical. With `step` also the saved
    /// bytes (which hold the divergence timer too) and the output of a following step
    /// (on clones): these cost a CRC, a clone and a step.
    fn check(&self, c: &Controller<T, K>, scratch: &mut [u8], step: Option<&Input<T>>, what: &str) {
        assert!(public_bits(c) == self.bits, "{what}: the state changed");
        if let Some(inp) = step {
            c.save(scratch).unwrap();
            assert!(scratch == self.bytes.as_slice(), "{what}: the saved state changed");
            let a = c.clone().step(inp, T::of(0.001));
            let b = self.twin.clone().step(inp, T::of(0.001));
            assert_eq!(output_bits(&a), output_bits(&b), "{what}: the next step differs");
        }
    }
}

/// The error a single-bit flip of `bit` at `byte` should give, by the order of the checks.
fn expected_flip_error(byte: usize, bit: usize, e: &PersistError) -> bool {
    match byte {
        0..=3 => matches!(e, PersistError::BadMagic),
        // Version 3 with its bit 0 flipped is version 2, which loads: the CRC refuses it.
        4 if bit == 0 => matches!(e, PersistError::BadCrc { .. }),
        4..=5 => matches!(e, PersistError::UnsupportedVersion { .. }),
        6 => matches!(e, PersistError::ScalarMismatch { .. }),
        7 => matches!(e, PersistError::BadReserved { .. }),
        8..=11 => matches!(e, PersistError::SizeMismatch { what: "neurons", .. }),
        12..=13 => matches!(e, PersistError::SizeMismatch { what: "inputs", .. }),
        14..=15 => matches!(e, PersistError::SizeMismatch { what: "outputs", .. }),
        _ => matches!(e, PersistError::BadCrc { .. }),
    }
}

// ---------------------------------------------------------------------------------------
// Round trip.

fn round_trip<T: Real, const K: usize>(seed: u64) {
    let cfg = config::<T>(50.0);
    let mut a = adapted::<T, K>(cfg, seed, 300);
    let bytes = saved(&a);
    // The timers are in the state and were running: the round trip carries them.
    let l = layout::<T, K>();
    assert!(get::<T>(&bytes, l.elapsed) > T::zero());
    assert!(get::<T>(&bytes, l.diverging) > T::zero(), "the divergence timer should be running");

    let mut b = Controller::<T, K>::new(cfg).unwrap();
    b.load(&bytes).unwrap();
    assert_eq!(saved(&b), bytes, "a loaded state saves the same bytes");
    let bits = |m: &[T]| m.iter().map(|x| x.to_f64().to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(b.weights().as_slice()), bits(a.weights().as_slice()));
    assert_eq!(bits(b.centers().as_slice()), bits(a.centers().as_slice()));
    assert_eq!(bits(b.widths().as_slice()), bits(a.widths().as_slice()));
    assert_eq!(bits(b.prior().weights().as_slice()), bits(a.prior().weights().as_slice()));
    assert_eq!(b.elapsed().to_f64().to_bits(), a.elapsed().to_f64().to_bits());
    assert_eq!(b.weight_norm().to_f64().to_bits(), a.weight_norm().to_f64().to_bits());
    assert!(b.phi().iter().all(|&p| p == T::zero()), "phi reads zero after a load");

    let mut rng = Rng::new(seed + 1);
    for i in 0..300 {
        let inp = random_input::<T>(&mut rng, 1.0);
        let dt = T::of(rng.range(0.0005, 0.002));
        let (oa, ob) = (a.step(&inp, dt), b.step(&inp, dt));
        assert_eq!(output_bits(&oa), output_bits(&ob), "step {i} after the load, K = {K}");
        assert!(!oa.faults.is_rejected());
    }
    assert_eq!(state_bits(&a), state_bits(&b));
    assert_eq!(saved(&a), saved(&b));
    // A reset goes to the loaded prior on both.
    a.reset();
    b.reset();
    let inp = random_input::<T>(&mut rng, 1.0);
    assert_eq!(output_bits(&a.step(&inp, T::of(0.001))), output_bits(&b.step(&inp, T::of(0.001))));
}

#[test]
fn round_trip_is_bit_exact() {
    round_trip::<f32, 25>(1);
    round_trip::<f64, 25>(2);
    round_trip::<f32, 1>(3);
    round_trip::<f64, 7>(4);
    round_trip::<f64, 33>(5);
    round_trip::<f32, 100>(6);
}

#[test]
fn round_trip_with_the_paper_config_and_no_prior() {
    let cfg = Config::<f64>::paper();
    let mut a = PaperController::<f64>::new(cfg).unwrap();
    let mut rng = Rng::new(9);
    for _ in 0..200 {
        a.step(&random_input(&mut rng, 1.0), 0.001);
    }
    let mut b = PaperController::<f64>::new(cfg).unwrap();
    b.load(&saved(&a)).unwrap();
    for _ in 0..200 {
        let inp = random_input(&mut rng, 1.0);
        assert_eq!(output_bits(&a.step(&inp, 0.001)), output_bits(&b.step(&inp, 0.001)));
    }
}

/// A mecanum layout whose 3 N m limit the random inputs below reach often.
pub(crate) fn wheels<T: Real>() -> WheelLayout<T, 4> {
    WheelLayout::mecanum(T::of(0.3), T::of(0.25), T::of(0.1), T::of(3.0)).unwrap()
}

/// The dormancy config of the tests: neurons fall asleep after 10 ms far.
pub(crate) fn dormant_config<T: Real>(w_max: f64) -> Config<T> {
    Config { dormancy: Some(Dormancy { sleep_after: T::of(0.01), ..Dormancy::default() }), ..config(w_max) }
}

/// Inputs that wander: each entry a random walk within +-`bound` (steps of 1 % of it),
/// so that neurons are near the input long enough to learn, then fall behind.
pub(crate) struct Walk([f64; 15], f64);

impl Walk {
    pub(crate) fn new(bound: f64) -> Self {
        Self([0.0; 15], bound)
    }

    pub(crate) fn next<T: Real>(&mut self, rng: &mut Rng) -> Input<T> {
        for x in &mut self.0 {
            *x = (*x + rng.sym(0.01 * self.1)).clamp(-self.1, self.1);
        }
        let r: common::Raw = core::array::from_fn(|v| core::array::from_fn(|j| self.0[3 * v + j]));
        common::input_of(&r)
    }
}

/// A controller with dormancy, stepped through `step_with_wheels` on wandering inputs
/// until (after `steps` at least) some neurons sleep, the weights are not zero and the
/// last allocation saturated.
pub(crate) fn dormant<T: Real, const K: usize>(seed: u64, steps: usize) -> Controller<T, K> {
    let mut rng = Rng::new(seed);
    let mut walk = Walk::new(3.0);
    let w = wheels::<T>();
    let mut c = Controller::<T, K>::new(dormant_config(50.0)).unwrap();
    for i in 0..steps + 20_000 {
        let (_, a) = c.step_with_wheels(&walk.next(&mut rng), T::of(0.001), &w);
        if i >= steps && a.saturated() && c.awake() < K && c.awake() > 0 && c.weight_norm() > T::of(0.1) {
            return c;
        }
    }
    panic!("no saturated step with sleeping neurons and non-zero weights");
}

/// The dormancy bookkeeping and the anti-windup memory survive a save and load into a
/// fresh controller: awake count, ids, and the following steps (with the wheels) bit for
/// bit, sleeps, wakes and placements included.
#[test]
fn dormancy_and_saturation_round_trip() {
    fn check<T: Real, const K: usize>(seed: u64) {
        let mut a = dormant::<T, K>(seed, 300);
        let bytes = saved(&a);
        let l = layout::<T, K>();
        assert_eq!(bytes[l.saturated], 1, "saved right after a saturated allocation");
        assert_eq!(u32::from_le_bytes(bytes[l.awake..l.awake + 4].try_into().unwrap()) as usize, a.awake());
        let mut b = Controller::<T, K>::new(dormant_config(50.0)).unwrap();
        b.load(&bytes).unwrap();
        assert_eq!(saved(&b), bytes);
        assert_eq!(b.awake(), a.awake());
        assert_eq!(b.neuron_ids(), a.neuron_ids());
        assert!(b.neuron_ids() != &core::array::from_fn::<u32, K, _>(|i| i as u32), "rows have moved");
        let w = wheels::<T>();
        let mut rng = Rng::new(seed + 1);
        let mut walk = Walk::new(3.0);
        let (mut held, mut moved, mut awake) = (0, 0, a.awake());
        for i in 0..2000 {
            let inp = walk.next::<T>(&mut rng);
            let (oa, aa) = a.step_with_wheels(&inp, T::of(0.001), &w);
            let (ob, ab) = b.step_with_wheels(&inp, T::of(0.001), &w);
            assert_eq!(output_bits(&oa), output_bits(&ob), "step {i} after the load");
            assert_eq!(oa.awake, ob.awake, "step {i}");
            assert_eq!(aa.torques, ab.torques, "step {i}");
            held += usize::from(oa.faults.contains(Faults::ANTI_WINDUP));
            moved += usize::from(oa.awake != awake);
            awake = oa.awake;
        }
        assert!(held > 0 && moved > 0, "anti-windup held {held} steps, the awake count moved {moved} times");
        assert_eq!(saved(&a), saved(&b));
    }
    check::<f64, 25>(21);
    check::<f32, 25>(22);
    check::<f64, 7>(23);
}

// ---------------------------------------------------------------------------------------
// The bytes are the documented format.

fn format_matches_the_table<T: Real, const K: usize>() {
    let c = adapted::<T, K>(config(50.0), 31, 100);
    let buf = saved(&c);
    let l = layout::<T, K>();
    assert_eq!(&buf[0..4], b"OMRS");
    assert_eq!(&buf[0..4], &persist::MAGIC);
    assert_eq!(u16::from_le_bytes([buf[4], buf[5]]), 3);
    assert_eq!(persist::VERSION, 3);
    assert_eq!(persist::PREVIOUS_VERSION, 2);
    assert_eq!(usize::from(buf[6]), l.b);
    assert_eq!(buf[7], 0);
    assert_eq!(u32::from_le_bytes(buf[8..12].try_into().unwrap()) as usize, K);
    assert_eq!(u16::from_le_bytes([buf[12], buf[13]]) as usize, INPUTS);
    assert_eq!(u16::from_le_bytes([buf[14], buf[15]]), 3);
    let b = l.b;
    let same = |at: usize, want: T| get::<T>(&buf, at).to_f64().to_bits() == want.to_f64().to_bits();
    // Column-major: entry (i, j) of a K-row matrix is at index j K + i.
    for (i, j) in [(0, 0), (K - 1, 0), (0, 11), (K / 2, 5), (K - 1, 11)] {
        assert!(same(l.net_centers + (j * K + i) * b, c.centers()[(i, j)]));
        assert!(same(l.prior_centers + (j * K + i) * b, c.prior().centers()[(i, j)]));
    }
    for i in [0, K / 2, K - 1] {
        assert!(same(l.net_widths + i * b, c.widths()[i]));
        assert!(same(l.prior_widths + i * b, c.prior().widths()[i]));
        for j in 0..3 {
            assert!(same(l.net_weights + (j * K + i) * b, c.weights()[(i, j)]));
            assert!(same(l.prior_weights + (j * K + i) * b, c.prior().weights()[(i, j)]));
        }
    }
    assert!(same(l.elapsed, c.elapsed()));
    // Without dormancy: every neuron awake in its own row, never stamped, never used;
    // no saturation memory after plain steps; the leak target is the prior.
    for i in 0..K {
        assert_eq!(u32_at(&buf, l.ids + 4 * i), i as u32);
        assert!(same(l.stamps + i * b, T::zero()));
        assert_eq!(buf[l.used + i], 0);
        for j in 0..3 {
            assert!(same(l.leak + (j * K + i) * b, c.prior().weights()[(i, j)]));
        }
    }
    assert_eq!(u32_at(&buf, l.awake), K as u32);
    assert_eq!(u32_at(&buf, l.cursor), 0);
    assert_eq!(buf[l.saturated], 0);
    assert!(buf[l.sat_tau..l.saturated].iter().all(|&x| x == 0), "no saturation: +0 wrenches");
    assert_eq!(T::sqrt_fast(get::<T>(&buf, l.w_norm2)).to_f64().to_bits(), c.weight_norm().to_f64().to_bits());
    let stored = u32::from_le_bytes(buf[l.crc..].try_into().unwrap());
    assert_eq!(stored, crc32(&buf[..l.crc]), "CRC-32/IEEE of everything before it");
}

fn u32_at(buf: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(buf[at..at + 4].try_into().unwrap())
}

/// The dormancy sections of a controller whose neurons sleep, wake and are placed.
fn dormancy_sections_match_the_table<T: Real, const K: usize>() {
    let c = dormant::<T, K>(35, 500);
    let buf = saved(&c);
    let l = layout::<T, K>();
    let b = l.b;
    let get_t = |at: usize| get::<T>(&buf, at).to_f64();
    let ids: Vec<u32> = (0..K).map(|i| u32_at(&buf, l.ids + 4 * i)).collect();
    assert_eq!(ids.as_slice(), c.neuron_ids().as_slice());
    assert_eq!(u32_at(&buf, l.awake) as usize, c.awake());
    assert!((u32_at(&buf, l.cursor) as usize) < K);
    assert!(buf[l.used..l.used + K].iter().all(|&u| u <= 1));
    assert!(buf[l.used..l.used + K].contains(&1), "some neuron was used");
    for i in 0..K {
        let st = get_t(l.stamps + i * b);
        assert!(st >= 0.0 && st <= c.elapsed().to_f64(), "stamp {i} = {st}");
        // The leak target's row is the prior's, or zero where novelty placed a neuron.
        let leak: Vec<f64> = (0..3).map(|j| get_t(l.leak + (j * K + i) * b)).collect();
        let prior: Vec<f64> = (0..3).map(|j| c.prior().weights()[(i, j)].to_f64()).collect();
        assert!(leak == prior || leak == [0.0; 3], "leak row {i}: {leak:?} against the prior's {prior:?}");
    }
    assert_eq!(buf[l.saturated], 1);
    assert!((0..3).any(|j| get_t(l.sat_tau + j * b) != 0.0), "the saturated wrench is stored");
    assert_eq!(T::sqrt_fast(get::<T>(&buf, l.w_norm2)).to_f64().to_bits(), c.weight_norm().to_f64().to_bits());
}

#[test]
fn saved_bytes_follow_the_format_table() {
    assert_eq!(crc32(b"123456789"), 0xcbf4_3926, "the reference CRC itself");
    format_matches_the_table::<f32, 25>();
    format_matches_the_table::<f64, 25>();
    format_matches_the_table::<f64, 3>();
    dormancy_sections_match_the_table::<f32, 25>();
    dormancy_sections_match_the_table::<f64, 25>();
    dormancy_sections_match_the_table::<f64, 9>();
    // 16 + (36 K + 7) B + 5 K + 9 + 4 at K = 25.
    assert_eq!(PaperController::<f32>::STATE_BYTES, 16 + 907 * 4 + 125 + 13);
    assert_eq!(PaperController::<f32>::STATE_BYTES, 3782);
    assert_eq!(PaperController::<f64>::STATE_BYTES, 7410);
}

#[test]
fn save_into_short_and_long_buffers() {
    let c = adapted::<f64, 25>(config(50.0), 41, 50);
    let n = PaperController::<f64>::STATE_BYTES;
    let mut short = vec![0xa5u8; n - 1];
    assert_eq!(c.save(&mut short), Err(PersistError::BufferTooSmall { needed: n }));
    assert!(short.iter().all(|&b| b == 0xa5), "a refused save writes nothing");
    assert_eq!(c.save(&mut []), Err(PersistError::BufferTooSmall { needed: n }));
    let mut long = vec![0xa5u8; n + 100];
    assert_eq!(c.save(&mut long), Ok(n));
    assert!(long[n..].iter().all(|&b| b == 0xa5), "bytes past the state are left alone");
    assert_eq!(&long[..n], saved(&c).as_slice());
}

// ---------------------------------------------------------------------------------------
// Refusals.

fn every_bit_flip_is_refused<T: Real, const K: usize>() -> usize {
    let mut c = adapted::<T, K>(config(50.0), 51, 200);
    let snap = Snapshot::of(&c);
    let mut buf = snap.bytes.clone();
    let mut scratch = vec![0u8; buf.len()];
    let inp = random_input::<T>(&mut Rng::new(52), 1.0);
    let mut flips = 0;
    for byte in 0..buf.len() {
        for bit in 0..8 {
            buf[byte] ^= 1 << bit;
            let e = c.load(&buf).expect_err("a single-bit flip must be refused");
            assert!(expected_flip_error(byte, bit, &e), "flip of byte {byte} bit {bit}: {e:?}");
            // The full comparison, saved bytes and a following step included, on a spread
            // of flips; everything the public API shows on every one.
            let step = (byte * 8 + bit) % 61 == 0;
            snap.check(&c, &mut scratch, step.then_some(&inp), "after a flip");
            buf[byte] ^= 1 << bit;
            flips += 1;
        }
    }
    // The unflipped buffer still loads.
    c.load(&buf).unwrap();
    flips
}

#[test]
fn every_single_bit_flip_is_refused_f32() {
    let t = std::time::Instant::now();
    assert_eq!(every_bit_flip_is_refused::<f32, 25>(), 8 * 3782);
    eprintln!("f32: every single-bit flip refused in {:?}", t.elapsed());
}

#[test]
fn every_single_bit_flip_is_refused_f64() {
    let t = std::time::Instant::now();
    assert_eq!(every_bit_flip_is_refused::<f64, 25>(), 8 * 7410);
    eprintln!("f64: every single-bit flip refused in {:?}", t.elapsed());
}

fn truncated_and_oversized<T: Real, const K: usize>() {
    let mut c = adapted::<T, K>(config(50.0), 61, 100);
    let snap = Snapshot::of(&c);
    let buf = snap.bytes.clone();
    let n = buf.len();
    let mut scratch = vec![0u8; n];
    let inp = random_input::<T>(&mut Rng::new(62), 1.0);
    for len in 0..n {
        let e = c.load(&buf[..len]).expect_err("a truncated buffer must be refused");
        assert_eq!(e, PersistError::Truncated { found: len, expected: n }, "length {len}");
        snap.check(&c, &mut scratch, (len % 97 == 0).then_some(&inp), "after a truncated load");
    }
    let mut rng = Rng::new(63);
    for extra in [1, 2, 3, 4, 5, 8, 15, 16, 100, n] {
        for fill in 0..3 {
            let mut long = buf.clone();
            long.extend((0..extra).map(|i| match fill {
                0 => 0,
                1 => (rng.next_u64() & 0xff) as u8,
                _ => buf[i % n],
            }));
            let e = c.load(&long).expect_err("an oversized buffer must be refused");
            assert_eq!(e, PersistError::TrailingBytes { found: n + extra, expected: n });
            snap.check(&c, &mut scratch, Some(&inp), "after an oversized load");
        }
    }
    // Oversized with a CRC at its end that is valid for everything before it.
    let mut long = buf.clone();
    long.extend([0u8; 8]);
    fix_crc(&mut long);
    assert_eq!(c.load(&long), Err(PersistError::TrailingBytes { found: n + 8, expected: n }));
    snap.check(&c, &mut scratch, Some(&inp), "after an oversized load with a valid trailing CRC");
}

#[test]
fn truncated_and_oversized_buffers_are_refused() {
    truncated_and_oversized::<f32, 25>();
    truncated_and_oversized::<f64, 25>();
}

pub(crate) fn refuse<T: Real, const K: usize>(c: &mut Controller<T, K>, buf: &[u8], want: PersistError, what: &str) {
    let snap = Snapshot::of(c);
    let mut scratch = vec![0u8; Controller::<T, K>::STATE_BYTES];
    let inp = random_input::<T>(&mut Rng::new(71), 1.0);
    assert_eq!(c.load(buf), Err(want), "{what}");
    snap.check(c, &mut scratch, Some(&inp), what);
}

#[test]
fn another_k_or_scalar_type_is_refused_with_the_right_error() {
    let mut c64 = adapted::<f64, 25>(config(50.0), 81, 100);
    let mut c32 = adapted::<f32, 25>(config(50.0), 82, 100);
    let k24 = saved(&adapted::<f64, 24>(config(50.0), 83, 10));
    let k26 = saved(&adapted::<f64, 26>(config(50.0), 84, 10));
    let k1 = saved(&adapted::<f64, 1>(config(50.0), 85, 10));
    let mismatch = |found, expected| PersistError::SizeMismatch { what: "neurons", found, expected };
    refuse(&mut c64, &k24, mismatch(24, 25), "K = 24 into K = 25");
    refuse(&mut c64, &k26, mismatch(26, 25), "K = 26 into K = 25");
    refuse(&mut c64, &k1, mismatch(1, 25), "K = 1 into K = 25");
    let s32 = saved(&c32);
    let s64 = saved(&c64);
    refuse(&mut c64, &s32, PersistError::ScalarMismatch { found: 4, expected: 8 }, "f32 into f64");
    refuse(&mut c32, &s64, PersistError::ScalarMismatch { found: 8, expected: 4 }, "f64 into f32");
    // f32 at K = 50 is nearly the length of f64 at K = 25: the header decides.
    let k50 = saved(&adapted::<f32, 50>(config(50.0), 86, 10));
    refuse(&mut c64, &k50, PersistError::ScalarMismatch { found: 4, expected: 8 }, "f32 K = 50 into f64 K = 25");
    refuse(&mut c32, &k50, mismatch(50, 25), "f32 K = 50 into f32 K = 25");
}

/// Header fields changed and the CRC made valid again: each check on its own.
#[test]
fn other_header_values_are_refused_even_with_a_valid_crc() {
    let mut c = adapted::<f64, 25>(config(50.0), 91, 100);
    let good = saved(&c);
    let edit = |at: usize, bytes: &[u8]| {
        let mut b = good.clone();
        b[at..at + bytes.len()].copy_from_slice(bytes);
        fix_crc(&mut b);
        b
    };
    refuse(&mut c, &edit(0, b"OMRT"), PersistError::BadMagic, "magic");
    refuse(&mut c, &edit(0, b"omrs"), PersistError::BadMagic, "magic, lower case");
    refuse(&mut c, &edit(4, &4u16.to_le_bytes()), PersistError::UnsupportedVersion { found: 4 }, "version 4");
    refuse(&mut c, &edit(4, &1u16.to_le_bytes()), PersistError::UnsupportedVersion { found: 1 }, "version 1");
    // A whole version-1 state (its layout: the sections up to `diverging`, where versions 2
    // and 3 have them too, then the CRC).
    let l = layout::<f64, 25>();
    let mut v1 = good[..l.leak].to_vec();
    v1[4..6].copy_from_slice(&1u16.to_le_bytes());
    v1.extend(crc32(&v1).to_le_bytes());
    assert_eq!(v1.len(), 16 + (32 * 25 + 3) * 8 + 4, "the size of a version-1 state");
    refuse(&mut c, &v1, PersistError::UnsupportedVersion { found: 1 }, "a version-1 state");
    refuse(&mut c, &edit(4, &0u16.to_le_bytes()), PersistError::UnsupportedVersion { found: 0 }, "version 0");
    refuse(&mut c, &edit(6, &[2]), PersistError::ScalarMismatch { found: 2, expected: 8 }, "scalar tag 2");
    refuse(&mut c, &edit(7, &[1]), PersistError::BadReserved { found: 1 }, "reserved byte");
    let size = |what, found, expected| PersistError::SizeMismatch { what, found, expected };
    refuse(&mut c, &edit(12, &13u16.to_le_bytes()), size("inputs", 13, 12), "inputs");
    refuse(&mut c, &edit(14, &4u16.to_le_bytes()), size("outputs", 4, 3), "outputs");
    refuse(&mut c, &edit(8, &u32::MAX.to_le_bytes()), size("neurons", u64::from(u32::MAX), 25), "K = u32::MAX");
    // Too short for a header: a prefix of the magic is a truncated state, anything else not a state.
    let n = good.len();
    refuse(&mut c, b"OM", PersistError::Truncated { found: 2, expected: n }, "2-byte prefix");
    refuse(&mut c, b"XY", PersistError::BadMagic, "2 bytes of something else");
    refuse(&mut c, &[], PersistError::Truncated { found: 0, expected: n }, "empty");
    // The CRC field itself, and a payload byte with the stored CRC kept.
    let mut b = good.clone();
    b[n - 1] ^= 0x80;
    let e = c.load(&b).unwrap_err();
    assert!(matches!(e, PersistError::BadCrc { .. }), "{e:?}");
    c.load(&good).unwrap();
}

fn crafted_contents<T: Real, const K: usize>() {
    let mut c = adapted::<T, K>(config(50.0), 101, 150);
    let good = saved(&c);
    let l = layout::<T, K>();
    let craft = |at: usize, x: T| {
        let mut b = good.clone();
        put(&mut b, at, x);
        fix_crc(&mut b);
        b
    };
    let t = T::of;
    let sections = [
        ("net.centers", l.net_centers, 12 * K),
        ("net.widths", l.net_widths, K),
        ("net.weights", l.net_weights, 3 * K),
        ("prior.centers", l.prior_centers, 12 * K),
        ("prior.widths", l.prior_widths, K),
        ("prior.weights", l.prior_weights, 3 * K),
        ("elapsed", l.elapsed, 1),
        ("elapsed_c", l.elapsed_c, 1),
        ("diverging", l.diverging, 1),
        ("leak", l.leak, 3 * K),
        ("stamps", l.stamps, K),
        ("w_norm2", l.w_norm2, 1),
        ("saturated.tau", l.sat_tau, 3),
    ];
    for (what, at, len) in sections {
        for idx in [0, len / 2, len - 1] {
            for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let b = craft(at + idx * l.b, t(x));
                refuse(&mut c, &b, PersistError::NotFinite { what }, &format!("{what}[{idx}] = {x}"));
            }
        }
        // A NaN with another payload and sign.
        let nan = T::read_le(&[0xff; 8]).unwrap();
        assert!(nan.to_f64().is_nan());
        refuse(&mut c, &craft(at, nan), PersistError::NotFinite { what }, &format!("{what}: negative NaN"));
    }
    // Widths: zero, negative, -0, so small or so large that 1 / (2 sigma^2) is not a
    // finite positive number.
    for (what, at) in [("net.widths", l.net_widths), ("prior.widths", l.prior_widths)] {
        for (idx, x) in [(0, 0.0), (K - 1, -1.0), (K / 2, -0.0)] {
            refuse(&mut c, &craft(at + idx * l.b, t(x)), PersistError::BadWidth { what, index: idx }, what);
        }
        let tiny = T::MIN_POSITIVE;
        refuse(&mut c, &craft(at + (K - 1) * l.b, tiny), PersistError::BadWidth { what, index: K - 1 }, "tiny");
        let huge = T::MAX;
        refuse(&mut c, &craft(at, huge), PersistError::BadWidth { what, index: 0 }, "huge");
    }
    // Negative times (and -0, which is not negative).
    for (what, at) in [("elapsed", l.elapsed), ("diverging", l.diverging), ("stamps", l.stamps + (K - 1) * l.b)] {
        refuse(&mut c, &craft(at, t(-1e-3)), PersistError::Negative { what }, what);
        let mut d = c.clone();
        d.load(&craft(at, t(-0.0))).unwrap();
    }
    // The unmodified buffer loads.
    c.load(&good).unwrap();
}

#[test]
fn non_finite_values_bad_widths_and_negative_times_are_refused_with_a_valid_crc() {
    crafted_contents::<f32, 25>();
    crafted_contents::<f64, 25>();
    crafted_contents::<f64, 8>();
}

/// The dormancy sections, `||W||^2` and the anti-windup memory, crafted with a valid CRC.
fn crafted_bookkeeping<T: Real, const K: usize>() {
    let t = T::of;
    let mut c = dormant::<T, K>(131, 300);
    let good = saved(&c);
    let l = layout::<T, K>();
    let craft = |edits: &[(usize, &[u8])]| {
        let mut b = good.clone();
        for &(at, bytes) in edits {
            b[at..at + bytes.len()].copy_from_slice(bytes);
        }
        fix_crc(&mut b);
        b
    };
    let scalar = |x: T| {
        let mut v = vec![0u8; l.b];
        x.write_le(&mut v);
        v
    };
    let ids: Vec<u32> = c.neuron_ids().to_vec();
    let awake = c.awake();
    assert!(awake > 0 && awake < K);

    // Ids: a repeat (row K-1 takes row 0's id), an id out of range, u32::MAX.
    let id0 = ids[0].to_le_bytes();
    let at_last = l.ids + 4 * (K - 1);
    refuse(&mut c, &craft(&[(at_last, &id0)]), PersistError::NotAPermutation { index: K - 1 }, "repeated id");
    let kk = (K as u32).to_le_bytes();
    refuse(&mut c, &craft(&[(l.ids + 4, &kk)]), PersistError::NotAPermutation { index: 1 }, "id K");
    let max = u32::MAX.to_le_bytes();
    refuse(&mut c, &craft(&[(l.ids, &max)]), PersistError::NotAPermutation { index: 0 }, "id u32::MAX");
    // Two ids exchanged is still a permutation: accepted, and the ids follow.
    let (a0, a1) = (ids[0].to_le_bytes(), ids[1].to_le_bytes());
    let mut d = c.clone();
    d.load(&craft(&[(l.ids, &a1), (l.ids + 4, &a0)])).unwrap();
    assert_eq!((d.neuron_ids()[0], d.neuron_ids()[1]), (ids[1], ids[0]));

    // Counts.
    let over = |what, found: u32, max: usize| PersistError::OutOfRange { what, found: found.into(), max: max as u64 };
    let k1 = (K as u32 + 1).to_le_bytes();
    refuse(&mut c, &craft(&[(l.awake, &k1)]), over("awake", K as u32 + 1, K), "awake K + 1");
    refuse(&mut c, &craft(&[(l.cursor, &kk)]), over("wake_cursor", K as u32, K - 1), "cursor K");
    refuse(&mut c, &craft(&[(l.cursor, &max)]), over("wake_cursor", u32::MAX, K - 1), "cursor u32::MAX");
    // Every neuron awake, or none, is a valid pool.
    let mut d = c.clone();
    d.load(&craft(&[(l.awake, &kk)])).unwrap();
    assert_eq!(d.awake(), K);
    d.load(&craft(&[(l.awake, &0u32.to_le_bytes())])).unwrap();
    assert_eq!(d.awake(), 0);

    // Flags.
    let flag = |what, index, found| PersistError::BadFlag { what, index, found };
    refuse(&mut c, &craft(&[(l.used + K / 2, &[2])]), flag("used", K / 2, 2), "used = 2");
    refuse(&mut c, &craft(&[(l.used, &[0xff])]), flag("used", 0, 0xff), "used = 255");
    refuse(&mut c, &craft(&[(l.saturated, &[2])]), flag("saturated", 0, 2), "saturated = 2");
    // The flag off with a wrench stored; the flag off with +0 wrenches loads (and -0 does not).
    let inconsistent = |what| PersistError::Inconsistent { what };
    assert_eq!(good[l.saturated], 1);
    refuse(&mut c, &craft(&[(l.saturated, &[0])]), inconsistent("saturated.tau"), "wrench without the flag");
    let zeros = vec![0u8; 3 * l.b];
    let mut d = c.clone();
    d.load(&craft(&[(l.saturated, &[0]), (l.sat_tau, &zeros)])).unwrap();
    let neg0 = scalar(t(-0.0));
    let b = craft(&[(l.saturated, &[0]), (l.sat_tau, &zeros), (l.sat_tau + l.b, &neg0)]);
    refuse(&mut c, &b, inconsistent("saturated.tau"), "-0 without the flag");

    // ||W||^2: negative, above w_max^2, not the weights' sum of squares (by a little and
    // by a lot); a few ulps off is summation order and loads.
    let n2 = get::<T>(&good, l.w_norm2);
    refuse(&mut c, &craft(&[(l.w_norm2, &scalar(t(-1.0)))]), PersistError::Negative { what: "w_norm2" }, "negative");
    let above = PersistError::AboveWeightBound { what: "w_norm2" };
    refuse(&mut c, &craft(&[(l.w_norm2, &scalar(t(50.0 * 50.0 * 1.01)))]), above, "above w_max^2");
    for f in [1.001, 0.999, 2.0, 0.0] {
        let b = craft(&[(l.w_norm2, &scalar(n2 * t(f)))]);
        refuse(&mut c, &b, inconsistent("w_norm2"), &format!("||W||^2 times {f}"));
    }
    let mut d = c.clone();
    let ulps = n2 * (T::one() + t(4.0) * T::EPS);
    d.load(&craft(&[(l.w_norm2, &scalar(ulps))])).unwrap();
    assert_eq!(d.weight_norm().to_f64().to_bits(), T::sqrt_fast(ulps).to_f64().to_bits(), "held as stored");

    // The leak target above w_max.
    let big = scalar(t(60.0));
    let b = craft(&[(l.leak + l.b, &big)]);
    refuse(&mut c, &b, PersistError::AboveWeightBound { what: "leak" }, "leak above w_max");

    // Sleeping neurons into a controller without dormancy; with every neuron awake it loads.
    let mut plain = Controller::<T, K>::new(config(50.0)).unwrap();
    let want = PersistError::SleepingWithoutDormancy { awake: awake as u64, neurons: K as u64 };
    refuse(&mut plain, &good, want, "sleeping neurons without dormancy");
    plain.load(&craft(&[(l.awake, &kk)])).unwrap();
    assert_eq!(plain.awake(), K);

    c.load(&good).unwrap();
}

#[test]
fn bad_bookkeeping_is_refused_with_a_valid_crc() {
    crafted_bookkeeping::<f32, 25>();
    crafted_bookkeeping::<f64, 25>();
    crafted_bookkeeping::<f64, 9>();
}

fn weights_above_w_max<T: Real, const K: usize>() {
    let t = T::of;
    let w_max = 10.0;
    let mut c = adapted::<T, K>(config(w_max), 111, 100);
    let good = saved(&c);
    let l = layout::<T, K>();
    for (what, at) in [("net.weights", l.net_weights), ("prior.weights", l.prior_weights)] {
        let with = |w: &dyn Fn(usize) -> f64| {
            let mut b = good.clone();
            for i in 0..3 * K {
                put(&mut b, at + i * l.b, t(w(i)));
            }
            // The stored ||W||^2 follows the online weights (it is checked against them).
            if what == "net.weights" {
                put(&mut b, l.w_norm2, t((0..3 * K).map(|i| w(i) * w(i)).sum::<f64>()));
            }
            fix_crc(&mut b);
            b
        };
        // One weight of 20: ||W|| = 20 > 10.
        let b = with(&|i| if i == 1 { 20.0 } else { 0.0 });
        refuse(&mut c, &b, PersistError::AboveWeightBound { what }, what);
        // Spread out: every weight 10 / sqrt(3 K) * 1.01.
        let each = w_max / ((3 * K) as f64).sqrt() * 1.01;
        refuse(&mut c, &with(&|_| each), PersistError::AboveWeightBound { what }, what);
        // Finite weights whose squares overflow.
        refuse(&mut c, &with(&|_| T::MAX.to_f64()), PersistError::AboveWeightBound { what }, "overflowing norm");
        // Exactly at the bound is within it.
        let mut d = c.clone();
        d.load(&with(&|i| if i == 3 * K - 1 { -w_max } else { 0.0 })).unwrap();
        assert_eq!(d.weight_norm(), if what == "net.weights" { t(w_max) } else { c.weight_norm() });
    }
    // A state saved under a looser bound does not load under a tighter one.
    let mut loose = adapted::<T, K>(config(f64::INFINITY), 112, 10);
    let big = SMatrix::<T, K, 3>::repeat(t(100.0));
    loose.set_weights(&big).unwrap();
    refuse(&mut c, &saved(&loose), PersistError::AboveWeightBound { what: "net.weights" }, "looser bound");
}

#[test]
fn weights_above_w_max_are_refused_with_a_valid_crc() {
    weights_above_w_max::<f32, 25>();
    weights_above_w_max::<f64, 25>();
}

/// Display of every error names what went wrong; they are `core::error::Error`s.
#[test]
fn errors_display_and_are_errors() {
    let all = [
        PersistError::BufferTooSmall { needed: 10 },
        PersistError::BadMagic,
        PersistError::UnsupportedVersion { found: 9 },
        PersistError::ScalarMismatch { found: 4, expected: 8 },
        PersistError::BadReserved { found: 3 },
        PersistError::SizeMismatch { what: "neurons", found: 24, expected: 25 },
        PersistError::Truncated { found: 5, expected: 10 },
        PersistError::TrailingBytes { found: 15, expected: 10 },
        PersistError::BadCrc { stored: 1, computed: 2 },
        PersistError::NotFinite { what: "net.weights" },
        PersistError::Negative { what: "elapsed" },
        PersistError::BadWidth { what: "prior.widths", index: 3 },
        PersistError::AboveWeightBound { what: "net.weights" },
        PersistError::Inconsistent { what: "w_norm2" },
        PersistError::NotAPermutation { index: 7 },
        PersistError::OutOfRange { what: "awake", found: 26, max: 25 },
        PersistError::BadFlag { what: "used", index: 4, found: 2 },
        PersistError::SleepingWithoutDormancy { awake: 3, neurons: 25 },
    ];
    let texts: Vec<String> = all.iter().map(|e| e.to_string()).collect();
    for (e, s) in all.iter().zip(&texts) {
        assert!(!s.is_empty());
        let _: &dyn core::error::Error = e;
    }
    let unique: std::collections::BTreeSet<_> = texts.iter().collect();
    assert_eq!(unique.len(), texts.len(), "{texts:#?}");
    assert!(texts[5].contains("24") && texts[5].contains("25") && texts[5].contains("neurons"));
    assert!(texts[11].contains("prior.widths[3]"));
    assert!(texts[13].contains("w_norm2"));
    assert!(texts[14].contains("ids[7]"));
    assert!(texts[15].contains("awake") && texts[15].contains("26") && texts[15].contains("25"));
    assert!(texts[16].contains("used[4]") && texts[16].contains('2'));
    assert!(texts[17].contains('3') && texts[17].contains("25") && texts[17].contains("dormancy"));
}
