//! Heap-free, proven on the host: a counting global allocator sees zero allocations,
//! reallocations and deallocations over more than 100 000 controller steps, every fault
//! path included (non-finite inputs and `dt`, `dt <= 0`, `dt > dt_max` under both
//! policies, finite inputs near overflow, refused and accepted writes of centers, widths
//! and weights, resets), plus wheel allocation and odometry on each step's wrench, and
//! offline fits of NN-A ([`omr_core::fit`]) on borrowed samples and a borrowed scratch
//! slice, accepted and refused, and persistence ([`Controller::save`] / [`Controller::load`]
//! into and from a borrowed buffer: accepted, corrupt, truncated, oversized, too small),
//! and dormant neurons (neurons sleeping, waking and placed by novelty, alone and with
//! every other improvement of `Config::improved`, then through the fault paths).
//!
//! Everything is constructed before counting starts. Counting is per thread (the test
//! harness allocates on its own threads while this runs), and this file holds a single
//! test so nothing else shares the process's allocator traffic in a way that matters.
//!
//! The other half of the proof, a `#![no_std]` binary that links with no allocator at
//! all, is `tests/firmware` (run by `tests/tests/it/firmware.rs`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

use omr_core::fit::{CenterInit, FitOptions, WidthInit, fit, scratch_len};
use omr_core::nalgebra::{SMatrix, SVector, Vector3};
use omr_core::{Config, Controller, Dormancy, DtPolicy, Faults, INPUTS, Input, Real, WheelLayout, integrate_pose};

// ---------------------------------------------------------------------------------------
// The counting allocator.

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static REALLOCS: AtomicUsize = AtomicUsize::new(0);
static DEALLOCS: AtomicUsize = AtomicUsize::new(0);
static BYTES: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // `const` and without a destructor: reading it never allocates, even during thread
    // start-up or tear-down.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

// SAFETY: every method forwards to `System` unchanged; the counters are side effects only.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Relaxed);
            BYTES.fetch_add(layout.size(), Relaxed);
        }
        // SAFETY: forwarded contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Relaxed);
            BYTES.fetch_add(layout.size(), Relaxed);
        }
        // SAFETY: forwarded contract.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            REALLOCS.fetch_add(1, Relaxed);
            BYTES.fetch_add(new_size, Relaxed);
        }
        // SAFETY: forwarded contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if counting() {
            DEALLOCS.fetch_add(1, Relaxed);
        }
        // SAFETY: forwarded contract.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
struct Counts {
    allocs: usize,
    reallocs: usize,
    deallocs: usize,
    bytes: usize,
}

fn snapshot() -> Counts {
    Counts {
        allocs: ALLOCS.load(Relaxed),
        reallocs: REALLOCS.load(Relaxed),
        deallocs: DEALLOCS.load(Relaxed),
        bytes: BYTES.load(Relaxed),
    }
}

// ---------------------------------------------------------------------------------------
// What runs while counting.

/// xorshift64*: deterministic, allocation-free inputs.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in [-1, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
    }
}

/// A fixed-capacity text buffer: `Display` of the error types must not allocate either.
struct Buf {
    bytes: [u8; 256],
    len: usize,
}

impl std::fmt::Write for Buf {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let end = self.len + s.len();
        if end > self.bytes.len() {
            return Err(std::fmt::Error);
        }
        self.bytes[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// Tallies of what the steps did, checked after counting stops.
#[derive(Debug, Default)]
struct Tally {
    steps: usize,
    rejected: usize,
    /// Steps that raised each fault flag, indexed by the flag's bit.
    flags: [usize; 16],
    non_finite_tau: usize,
    weights_not_finite: usize,
    above_w_max: usize,
    rejected_changed_state: usize,
    rejected_nonzero_tau: usize,
    above_max_clamped: usize,
    above_max_refused: usize,
    writes_ok: usize,
    writes_refused: usize,
    fits_ok: usize,
    fits_refused: usize,
    refused_changed_state: usize,
    resets: usize,
    display_bytes: usize,
    wheel_non_finite: usize,
    saves: usize,
    saves_refused: usize,
    loads_ok: usize,
    loads_refused: usize,
    load_changed_state: usize,
    /// Dormancy: steps in which the number awake fell, steps in which it rose, the
    /// fewest awake seen (relative to K, in percent).
    dormancy_sleeps: usize,
    dormancy_wakes: usize,
    dormancy_min_awake_pct: usize,
}

/// Prepared before counting: valid and invalid replacements for the network.
struct Writes<T: Real, const K: usize> {
    centers: SMatrix<T, K, INPUTS>,
    centers_nan: SMatrix<T, K, INPUTS>,
    widths: SVector<T, K>,
    widths_bad: [SVector<T, K>; 4],
    weights: SMatrix<T, K, 3>,
    weights_inf: SMatrix<T, K, 3>,
    weights_huge: SMatrix<T, K, 3>,
}

impl<T: Real, const K: usize> Writes<T, K> {
    fn new(rng: &mut Rng) -> Self {
        let t = T::of;
        let centers = SMatrix::from_fn(|_, _| t(rng.unit()));
        let mut centers_nan = centers;
        centers_nan[(K / 2, 7)] = t(f64::NAN);
        let widths = SVector::from_fn(|_, _| t(0.5 + rng.unit().abs()));
        let mut widths_bad = [widths; 4];
        widths_bad[0][K - 1] = T::zero();
        widths_bad[1][0] = t(-1.0);
        widths_bad[2][K / 3] = t(f64::NAN);
        // So small that 1 / (2 sigma^2) overflows.
        widths_bad[3][K / 4] = T::MIN_POSITIVE;
        let weights = SMatrix::from_fn(|_, _| t(0.1 * rng.unit()));
        let mut weights_inf = weights;
        weights_inf[(1, 2)] = t(f64::INFINITY);
        let weights_huge = SMatrix::repeat(t(1e6));
        Self { centers, centers_nan, widths, widths_bad, weights, weights_inf, weights_huge }
    }
}

/// A random input with entries uniform in `[-scale, scale)` (headings four times that).
fn input<T: Real>(rng: &mut Rng, scale: f64) -> Input<T> {
    let mut v = [T::zero(); 15];
    for (k, x) in v.iter_mut().enumerate() {
        let heading = k == 2 || k == 8;
        *x = T::of(rng.unit() * scale * if heading { 4.0 } else { 1.0 });
    }
    Input {
        q: Vector3::new(v[0], v[1], v[2]),
        v: Vector3::new(v[3], v[4], v[5]),
        q_d: Vector3::new(v[6], v[7], v[8]),
        dq_d: Vector3::new(v[9], v[10], v[11]),
        ddq_d: Vector3::new(v[12], v[13], v[14]),
    }
}

fn set_entry<T: Real>(inp: &mut Input<T>, k: usize, x: T) {
    let v = match k / 3 {
        0 => &mut inp.q,
        1 => &mut inp.v,
        2 => &mut inp.q_d,
        3 => &mut inp.dq_d,
        _ => &mut inp.ddq_d,
    };
    v[k % 3] = x;
}

fn bits<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>, i: usize) -> u64 {
    m.as_slice()[i].to_f64().to_bits()
}

fn same_state<T: Real, const K: usize>(a: &Controller<T, K>, b: &Controller<T, K>) -> bool {
    let w = (0..K * 3).all(|i| bits(a.weights(), i) == bits(b.weights(), i));
    let c = (0..K * INPUTS).all(|i| bits(a.centers(), i) == bits(b.centers(), i));
    let s = (0..K).all(|i| a.widths()[i].to_f64().to_bits() == b.widths()[i].to_f64().to_bits());
    w && c && s && a.weight_norm().to_f64().to_bits() == b.weight_norm().to_f64().to_bits()
}

/// Runs `steps` steps of `ctrl` through every path. `shadow` is a scratch copy (made
/// before counting) used to check that refused steps and writes leave the state as it was.
fn exercise<T: Real, const K: usize>(
    ctrl: &mut Controller<T, K>,
    shadow: &mut Controller<T, K>,
    writes: &Writes<T, K>,
    wheels: &WheelLayout<T, 4>,
    rng: &mut Rng,
    steps: usize,
    tally: &mut Tally,
) {
    let t = T::of;
    let dt_max = ctrl.config().dt_max;
    let w_max = ctrl.config().w_max;
    let mut q_plant = Vector3::<T>::zeros();
    let mut buf = Buf { bytes: [0; 256], len: 0 };

    for i in 0..steps {
        // Mostly ordinary inputs of ordinary size; every path below in rotation.
        let mut inp = input::<T>(rng, 1.0);
        let mut dt = t(0.001 * (1.0 + rng.unit()).max(0.01));
        let check_state = i % 10 < 4;
        match i % 40 {
            1 => set_entry(&mut inp, (i / 40) % 15, t(f64::NAN)),
            2 => set_entry(&mut inp, (i / 40) % 15, t(f64::INFINITY)),
            3 => set_entry(&mut inp, (i / 40) % 15, t(f64::NEG_INFINITY)),
            4 => dt = T::zero(),
            5 => dt = t(-0.001),
            6 => dt = t(f64::NAN),
            7 => dt = t(f64::INFINITY),
            8 => dt = dt_max * t(3.0),
            // Finite but near overflow: out of range, refused.
            9 => set_entry(&mut inp, (i / 40) % 15, T::MAX * t(0.5)),
            // Magnitudes across the decades the type can hold.
            10 => {
                let decades = if T::MAX.to_f64() > 1e300 { 300.0 } else { 36.0 };
                let scale = 10f64.powf(decades * rng.unit().abs()).min(T::MAX.to_f64());
                inp = input::<T>(rng, scale);
            }
            11 => inp = input::<T>(rng, 1e-30),
            12 => inp = Input::zeros(),
            _ => {}
        }

        if check_state {
            shadow.clone_from(ctrl);
        }
        let out = ctrl.step(&inp, dt);
        tally.steps += 1;
        for (b, n) in tally.flags.iter_mut().enumerate() {
            if out.faults.bits() & (1 << b) != 0 {
                *n += 1;
            }
        }
        if !out.tau.iter().all(|x| x.is_finite()) {
            tally.non_finite_tau += 1;
        }
        if out.faults.contains(Faults::DT_ABOVE_MAX) {
            if out.faults.is_rejected() {
                tally.above_max_refused += 1;
            } else if out.dt_used == dt_max {
                tally.above_max_clamped += 1;
            }
        }
        if out.faults.is_rejected() {
            tally.rejected += 1;
            if out.tau != Vector3::zeros() {
                tally.rejected_nonzero_tau += 1;
            }
            if check_state && !same_state(ctrl, shadow) {
                tally.rejected_changed_state += 1;
            }
        }
        if !ctrl.weights().iter().all(|x| x.is_finite()) {
            tally.weights_not_finite += 1;
        }
        if ctrl.weight_norm() > w_max {
            tally.above_w_max += 1;
        }

        // The firmware path after the step: allocation to wheels, odometry, pose update.
        let alloc = wheels.allocate(&out.tau);
        let speeds = wheels.wheel_speeds(&inp.v);
        let v_odo = wheels.body_velocity(&speeds);
        if !(alloc.torques.iter().all(|x| x.is_finite()) && alloc.scale.is_finite()) {
            tally.wheel_non_finite += 1;
        }
        if v_odo.iter().all(|x| x.is_finite()) && v_odo.norm() < t(10.0) {
            q_plant = integrate_pose(&q_plant, &v_odo, t(0.001));
        }

        // Network writes, accepted and refused, and resets, now and then.
        if i % 97 == 0 {
            let k = (i / 97) % 10;
            shadow.clone_from(ctrl);
            let r = match k {
                0 => ctrl.set_weights(&writes.weights),
                1 => ctrl.set_weights(&writes.weights_inf),
                2 => ctrl.set_weights(&writes.weights_huge),
                3 => ctrl.set_centers(&writes.centers),
                4 => ctrl.set_centers(&writes.centers_nan),
                5 => ctrl.set_widths(&writes.widths),
                6..=9 => ctrl.set_widths(&writes.widths_bad[k - 6]),
                _ => unreachable!(),
            };
            match r {
                Ok(()) => tally.writes_ok += 1,
                Err(e) => {
                    tally.writes_refused += 1;
                    if !same_state(ctrl, shadow) {
                        tally.refused_changed_state += 1;
                    }
                    buf.len = 0;
                    let _ = write!(buf, "{e}");
                    tally.display_bytes += buf.len;
                }
            }
        }
        if i % 4999 == 4998 {
            ctrl.reset();
            tally.resets += 1;
        }
    }
    // Keep the pose integration observable.
    std::hint::black_box(q_plant);
}

/// Persistence through a borrowed buffer (`buf`, at least `STATE_BYTES + 8` long), every
/// path: save (and a refused save into a short slice), load back, and refused loads of a
/// corrupt, truncated and oversized buffer, each checked against `shadow`.
fn persist_paths<T: Real, const K: usize>(
    ctrl: &mut Controller<T, K>,
    shadow: &mut Controller<T, K>,
    buf: &mut [u8],
    rounds: usize,
    tally: &mut Tally,
) {
    let n = Controller::<T, K>::STATE_BYTES;
    let mut text = Buf { bytes: [0; 256], len: 0 };
    for round in 0..rounds {
        if ctrl.save(&mut buf[..n - 1]).is_err() {
            tally.saves_refused += 1;
        }
        match ctrl.save(buf) {
            Ok(_) => tally.saves += 1,
            Err(_) => continue,
        }
        match ctrl.load(&buf[..n]) {
            Ok(()) => tally.loads_ok += 1,
            Err(_) => tally.loads_refused += 1,
        }
        shadow.clone_from(ctrl);
        let at = (round * 131) % n;
        buf[at] ^= 1 << (round % 8);
        let refused = [ctrl.load(&buf[..n]), ctrl.load(&buf[..n - 1 - round % 16]), ctrl.load(&buf[..n + 8])];
        buf[at] ^= 1 << (round % 8);
        for r in refused {
            match r {
                Ok(()) => tally.loads_ok += 1,
                Err(e) => {
                    tally.loads_refused += 1;
                    text.len = 0;
                    let _ = write!(text, "{e}");
                    tally.display_bytes += text.len;
                }
            }
        }
        if !same_state(ctrl, shadow) {
            tally.load_changed_state += 1;
        }
    }
}

/// Dormancy's own paths: an input that wanders and now and then jumps to another
/// region, so that neurons sleep, wake (round robin and novelty) and slots are placed.
fn dormancy_paths<T: Real, const K: usize>(
    ctrl: &mut Controller<T, K>,
    rng: &mut Rng,
    steps: usize,
    tally: &mut Tally,
) {
    let mut x = [0.0f64; 15];
    let mut last = ctrl.awake();
    for i in 0..steps {
        if i % 600 == 0 {
            for v in x.iter_mut() {
                *v = 1.5 * rng.unit();
            }
        }
        for v in x.iter_mut() {
            *v += 0.004 * rng.unit();
        }
        let v = |k: usize| Vector3::new(T::of(x[k]), T::of(x[k + 1]), T::of(x[k + 2]));
        let inp = Input { q: v(0), v: v(3), q_d: v(6), dq_d: v(9), ddq_d: v(12) };
        let out = ctrl.step(&inp, T::of(0.001));
        tally.steps += 1;
        if !out.tau.iter().all(|x| x.is_finite()) {
            tally.non_finite_tau += 1;
        }
        if ctrl.weight_norm() > ctrl.config().w_max {
            tally.above_w_max += 1;
        }
        match out.awake.cmp(&last) {
            std::cmp::Ordering::Less => tally.dormancy_sleeps += 1,
            std::cmp::Ordering::Greater => tally.dormancy_wakes += 1,
            std::cmp::Ordering::Equal => {}
        }
        last = out.awake;
        tally.dormancy_min_awake_pct = tally.dormancy_min_awake_pct.min(100 * out.awake / K);
    }
}

/// Samples for the offline fits: a rigid body's inverse dynamics on random inputs.
fn fit_samples(rng: &mut Rng, n: usize) -> (Vec<[f64; INPUTS]>, Vec<[f64; 3]>) {
    let mut xs = Vec::with_capacity(n);
    let mut ts = Vec::with_capacity(n);
    for _ in 0..n {
        let x: [f64; INPUTS] = core::array::from_fn(|_| 0.5 * rng.unit());
        ts.push([10.0 * x[0] + 2.0 * x[6], 10.0 * x[1] + 2.0 * x[7], x[2] + 0.5 * x[8]]);
        xs.push(x);
    }
    (xs, ts)
}

/// Fits with every center and width option, and refused fits (no samples, mismatched
/// lengths, a short scratch slice, a NaN sample). Returns (fits that ran, fits refused).
fn fits(xs: &[[f64; INPUTS]], ts: &[[f64; 3]], bad: &[[f64; INPUTS]], scratch: &mut [f64]) -> (usize, usize) {
    let (mut ok, mut refused) = (0, 0);
    let base = FitOptions::<f64> { max_epochs: 20, ..FitOptions::default() };
    let options = [
        base,
        FitOptions { centers: CenterInit::KMeansPlusPlus { seed: 3, iterations: 5 }, ..base },
        FitOptions { widths: WidthInit::NearestCenter { factor: 1.5 }, ..base },
    ];
    let mut last = 0.0;
    for opts in &options {
        match fit::<f64, 25>(xs, ts, opts, scratch, |_, e| last = e) {
            Ok((net, report)) => {
                ok += 1;
                std::hint::black_box((net, report));
            }
            Err(_) => refused += 1,
        }
    }
    let short = scratch.len() - 1;
    for r in [
        fit::<f64, 25>(&xs[..0], &ts[..0], &base, scratch, |_, _| {}),
        fit::<f64, 25>(xs, &ts[1..], &base, scratch, |_, _| {}),
        fit::<f64, 25>(xs, ts, &base, &mut scratch[..short], |_, _| {}),
        fit::<f64, 25>(bad, ts, &base, scratch, |_, _| {}),
    ] {
        match r {
            Ok(_) => ok += 1,
            Err(_) => refused += 1,
        }
    }
    std::hint::black_box(last);
    (ok, refused)
}

// ---------------------------------------------------------------------------------------

/// Steps per controller: 4 x 30 000 at K = 25 (f32, f64; each under both `dt` policies)
/// and 4 x 4 000 at K = 400, 136 000 in all; with dormancy on, 4 x 15 000 at K = 25 and
/// 2 x 4 000 at K = 400 on its own paths, then 3 more runs through every fault path.
const STEPS_SMALL: usize = 30_000;
const STEPS_LARGE: usize = 4_000;

fn config<T: Real>(policy: DtPolicy, w_max: f64) -> Config<T> {
    Config { dt_policy: policy, w_max: T::of(w_max), seed: 7, ..Config::paper() }
}

/// Dormancy on (a short `sleep_after` so that its paths run often), alone or with every
/// other improvement of `Config::improved`.
fn dormant<T: Real>(policy: DtPolicy, w_max: f64, improved: bool) -> Config<T> {
    let d = Dormancy { sleep_after: T::of(0.05), ..Dormancy::default() };
    let base = if improved { Config { dt_policy: policy, ..Config::improved() } } else { config(policy, w_max) };
    Config { w_max: T::of(w_max), seed: 7, dormancy: Some(d), ..base }
}

fn run_all() -> (Counts, Tally, [bool; 2]) {
    // Everything that could allocate happens here, before counting.
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut a32 = Controller::<f32, 25>::new(config(DtPolicy::Clamp, f64::INFINITY)).unwrap();
    let mut b32 = Controller::<f32, 25>::new(config(DtPolicy::Refuse, 50.0)).unwrap();
    let mut a64 = Controller::<f64, 25>::new(config(DtPolicy::Clamp, f64::INFINITY)).unwrap();
    let mut b64 = Controller::<f64, 25>::new(config(DtPolicy::Refuse, 50.0)).unwrap();
    let mut c32 = Box::new(Controller::<f32, 400>::new(config(DtPolicy::Clamp, 30.0)).unwrap());
    let mut d32 = Box::new(Controller::<f32, 400>::new(config(DtPolicy::Refuse, f64::INFINITY)).unwrap());
    let mut c64 = Box::new(Controller::<f64, 400>::new(config(DtPolicy::Clamp, 30.0)).unwrap());
    let mut d64 = Box::new(Controller::<f64, 400>::new(config(DtPolicy::Refuse, f64::INFINITY)).unwrap());
    let mut e32 = Controller::<f32, 25>::new(dormant(DtPolicy::Clamp, 50.0, false)).unwrap();
    let mut f32_ = Controller::<f32, 25>::new(dormant(DtPolicy::Refuse, f64::INFINITY, true)).unwrap();
    let mut e64 = Controller::<f64, 25>::new(dormant(DtPolicy::Refuse, 50.0, true)).unwrap();
    let mut f64_ = Controller::<f64, 25>::new(dormant(DtPolicy::Clamp, f64::INFINITY, false)).unwrap();
    let mut g32 = Box::new(Controller::<f32, 400>::new(dormant(DtPolicy::Clamp, 30.0, false)).unwrap());
    let mut g64 = Box::new(Controller::<f64, 400>::new(dormant(DtPolicy::Refuse, f64::INFINITY, true)).unwrap());
    let mut s32 = a32.clone();
    let mut s64 = a64.clone();
    let mut l32 = c32.clone();
    let mut l64 = c64.clone();
    let w32_25 = Writes::<f32, 25>::new(&mut rng);
    let w64_25 = Writes::<f64, 25>::new(&mut rng);
    let w32_400 = Box::new(Writes::<f32, 400>::new(&mut rng));
    let w64_400 = Box::new(Writes::<f64, 400>::new(&mut rng));
    let wh32 = WheelLayout::<f32, 4>::mecanum(0.228, 0.158, 0.0475, 30.0).unwrap();
    let wh64 = WheelLayout::<f64, 4>::mecanum(0.228, 0.158, 0.0475, 30.0).unwrap();
    let (fit_x, fit_t) = fit_samples(&mut rng, 300);
    let mut fit_bad = fit_x.clone();
    fit_bad[17][4] = f64::NAN;
    let mut scratch = vec![0.0; scratch_len(25)];
    let mut state_buf = vec![0u8; Controller::<f64, 400>::STATE_BYTES + 8];
    let mut tally = Tally { dormancy_min_awake_pct: 100, ..Tally::default() };

    COUNTING.with(|c| c.set(true));
    let before = snapshot();

    (tally.fits_ok, tally.fits_refused) = fits(&fit_x, &fit_t, &fit_bad, &mut scratch);

    exercise(&mut a32, &mut s32, &w32_25, &wh32, &mut rng, STEPS_SMALL, &mut tally);
    exercise(&mut b32, &mut s32, &w32_25, &wh32, &mut rng, STEPS_SMALL, &mut tally);
    exercise(&mut a64, &mut s64, &w64_25, &wh64, &mut rng, STEPS_SMALL, &mut tally);
    exercise(&mut b64, &mut s64, &w64_25, &wh64, &mut rng, STEPS_SMALL, &mut tally);
    exercise(&mut *c32, &mut *l32, &w32_400, &wh32, &mut rng, STEPS_LARGE, &mut tally);
    exercise(&mut *d32, &mut *l32, &w32_400, &wh32, &mut rng, STEPS_LARGE, &mut tally);
    exercise(&mut *c64, &mut *l64, &w64_400, &wh64, &mut rng, STEPS_LARGE, &mut tally);
    exercise(&mut *d64, &mut *l64, &w64_400, &wh64, &mut rng, STEPS_LARGE, &mut tally);

    // Dormancy: its own paths, then every fault path with neurons asleep.
    dormancy_paths(&mut e32, &mut rng, STEPS_SMALL / 2, &mut tally);
    dormancy_paths(&mut f32_, &mut rng, STEPS_SMALL / 2, &mut tally);
    dormancy_paths(&mut e64, &mut rng, STEPS_SMALL / 2, &mut tally);
    dormancy_paths(&mut f64_, &mut rng, STEPS_SMALL / 2, &mut tally);
    dormancy_paths(&mut *g32, &mut rng, STEPS_LARGE, &mut tally);
    dormancy_paths(&mut *g64, &mut rng, STEPS_LARGE, &mut tally);
    exercise(&mut e32, &mut s32, &w32_25, &wh32, &mut rng, STEPS_LARGE, &mut tally);
    exercise(&mut e64, &mut s64, &w64_25, &wh64, &mut rng, STEPS_LARGE, &mut tally);
    exercise(&mut *g64, &mut *l64, &w64_400, &wh64, &mut rng, STEPS_LARGE / 2, &mut tally);

    persist_paths(&mut a32, &mut s32, &mut state_buf, 20, &mut tally);
    persist_paths(&mut a64, &mut s64, &mut state_buf, 20, &mut tally);
    persist_paths(&mut *c32, &mut *l32, &mut state_buf, 5, &mut tally);
    persist_paths(&mut *c64, &mut *l64, &mut state_buf, 5, &mut tally);

    let after = snapshot();
    COUNTING.with(|c| c.set(false));

    let delta = Counts {
        allocs: after.allocs - before.allocs,
        reallocs: after.reallocs - before.reallocs,
        deallocs: after.deallocs - before.deallocs,
        bytes: after.bytes - before.bytes,
    };
    // Sanity of the instrument itself: with counting on, an allocation is seen.
    COUNTING.with(|c| c.set(true));
    let probe_before = snapshot().allocs;
    let probe = std::hint::black_box(vec![1u8; 64]);
    let probe_after = snapshot().allocs;
    drop(probe);
    COUNTING.with(|c| c.set(false));
    let sees = [probe_after == probe_before + 1, snapshot().deallocs > after.deallocs];
    (delta, tally, sees)
}

#[test]
fn no_heap_allocation_over_100k_steps_with_every_fault_path() {
    // A thread of its own with a generous stack: the K = 400 networks and their shadow
    // copies live on it in debug builds. The spawn allocates, but before counting starts,
    // and only this thread ever turns counting on.
    let (counts, tally, sees) =
        std::thread::Builder::new().stack_size(64 << 20).spawn(run_all).unwrap().join().unwrap();

    println!("counted region: {counts:?}");
    for (name, flag) in Faults::all().iter_names() {
        println!("  {name:>16}: {} steps", tally.flags[flag.bits().trailing_zeros() as usize]);
    }
    println!("{tally:#?}");
    assert_eq!(sees, [true, true], "the counting allocator must see an allocation and a deallocation it is shown");
    assert_eq!(counts, Counts::default(), "the controller allocated on the heap");

    // The run went through what it claims to.
    assert!(tally.steps >= 100_000, "{} steps", tally.steps);
    let f = |flag: Faults| tally.flags[flag.bits().trailing_zeros() as usize];
    for (name, flag) in [
        ("REJECTED", Faults::REJECTED),
        ("INPUT_NOT_FINITE", Faults::INPUT_NOT_FINITE),
        ("DT_NOT_FINITE", Faults::DT_NOT_FINITE),
        ("DT_NOT_POSITIVE", Faults::DT_NOT_POSITIVE),
        ("DT_ABOVE_MAX", Faults::DT_ABOVE_MAX),
        ("OUT_OF_RANGE", Faults::OUT_OF_RANGE),
        ("WEIGHT_BOUND", Faults::WEIGHT_BOUND),
    ] {
        assert!(f(flag) > 0, "no step raised {name}");
    }
    // DT_ABOVE_MAX under both policies: some clamped (accepted), some refused.
    assert!(tally.above_max_clamped > 0 && tally.above_max_refused > 0, "{tally:?}");
    assert!(tally.writes_ok > 0 && tally.writes_refused > 0, "{tally:?}");
    assert!(tally.resets > 0 && tally.display_bytes > 0);
    assert_eq!((tally.fits_ok, tally.fits_refused), (3, 4), "offline fits: 3 must run, 4 must be refused");
    let persisted = (tally.saves, tally.saves_refused, tally.loads_ok, tally.loads_refused);
    assert_eq!(persisted, (50, 50, 50, 150), "persistence: saves, refused saves, loads, refused loads");
    assert_eq!(tally.load_changed_state, 0, "a refused load changed the state");
    assert!(tally.dormancy_sleeps > 0 && tally.dormancy_wakes > 0, "dormancy: {tally:?}");
    assert!(tally.dormancy_min_awake_pct < 50, "dormancy: at least half asleep at some point ({tally:?})");

    // And the safety contract held along the way.
    assert_eq!(tally.non_finite_tau, 0, "non-finite tau");
    assert_eq!(tally.weights_not_finite, 0, "non-finite weights");
    assert_eq!(tally.above_w_max, 0, "||W|| above w_max");
    assert_eq!(tally.rejected_nonzero_tau, 0, "a rejected step returned a non-zero wrench");
    assert_eq!(tally.rejected_changed_state, 0, "a rejected step changed the state");
    assert_eq!(tally.refused_changed_state, 0, "a refused write changed the state");
    assert_eq!(tally.wheel_non_finite, 0, "non-finite wheel torques");
}
