//! Instruction counts of omr-core's step, per input class, in the scalar `no_std` build
//! that firmware links (no `std`, so no AVX dispatch: the baseline x86_64 copy of every
//! kernel, `panic = "abort"`, fat LTO).
//!
//! Run under callgrind by `scripts/instr-counts.sh`, which counts each call of [`probe`]
//! on its own: callgrind collects only inside `omr_probe` (`--collect-atstart=no
//! --toggle-collect=omr_probe`) and writes one profile after every call
//! (`--dump-after=omr_probe`), so the n-th profile is the exact cost of the n-th probe.
//! This binary prints one line per probe, in call order (`probe <instantiation> <class>
//! <awake after> <faults after>`), which the script pairs with the profiles. No client
//! requests: the binary runs unchanged outside valgrind.
//!
//! Each class is checked to be what its name says (the robust term saturated, the step
//! refused, the weights projected, every neuron asleep...); a class that is not ends the
//! run with a non-zero exit code and a `FAILED` line, so the table cannot mislabel one.
//!
//! Input classes, for each instantiation (`Config::paper()`, seed 7; dormancy classes with
//! `Dormancy::default()` added), 64 steps each unless said otherwise, 1 ms apart:
//!
//! - `nominal`: the benches' ring (64 inputs over one period of the paper's eq. 35
//!   reference, tracking errors of a few cm, mm/s and mrad), weights warmed up over 1000
//!   steps of it;
//! - `zero-error`: the same references followed exactly (`e = de = s = 0`);
//! - `large-error`: errors of 1 m, 1 m, 0.5 rad and 1 m/s: the robust term saturated;
//! - `nan-refused`: the ring with a NaN in `q[0]`: refused;
//! - `dt-clamped`: the ring with `dt = 10 dt_max`: run with `dt_max`;
//! - `projection`: `w_max` at half the warmed-up norm, the large errors all of one sign
//!   (after 1000 steps of them): every step scales the weights back to `w_max`;
//! - `dormancy-asleep`: a reference far from every center followed exactly for 0.6 s, so
//!   every neuron sleeps; then 64 more such steps (4 wake tests each, none wakes);
//! - `dormancy-awake`: dormancy on, 400 steps of the ring (before anything may sleep),
//!   then 64 more: every neuron awake;
//! - `every-near`: the same with every width 20, so that every neuron is near (`phi`
//!   at least 0.94, above the activation threshold) in every step: the costliest
//!   all-awake step;
//! - `wake-burst`: from the all-asleep state, one step back in the middle of the centers
//!   with a large error (wake tests, novelty's nearest-sleeper search over all `K`, a
//!   wake-up or a placement), 8 times from different inputs;
//! - `sleep-burst`: every neuron awake and far, then the 24 steps around `sleep_after`:
//!   in one of them all `K` fall asleep together;
//! - `save`, `load`: one call each on the warmed-up state (`load` into a fresh controller).

#![no_std]
#![no_main]

#[path = "rt.rs"]
mod rt;

use core::hint::black_box;

use omr_core::nalgebra::{ComplexField, Vector3};
use omr_core::{Config, Controller, Dormancy, Faults, Input, Output, Real};
use rt::{Out, exit};

/// The one function callgrind counts: runs `f` once.
#[unsafe(no_mangle)]
#[inline(never)]
pub fn omr_probe(f: &mut dyn FnMut()) {
    f();
}

/// Buffer for `save` and `load`, sized for the largest instantiation.
const STATE_MAX: usize = Controller::<f64, 400>::STATE_BYTES;

/// Exit code when a class was not what it claims.
const MISLABELLED: i32 = 1;

extern "C" fn firmware_main() -> ! {
    let mut out = Out;
    let mut code = 0;
    code |= instantiation::<f32, 25>("f32-K25", &mut out);
    code |= instantiation::<f64, 25>("f64-K25", &mut out);
    code |= instantiation::<f32, 100>("f32-K100", &mut out);
    code |= instantiation::<f64, 100>("f64-K100", &mut out);
    code |= instantiation::<f32, 400>("f32-K400", &mut out);
    code |= instantiation::<f64, 400>("f64-K400", &mut out);
    out.str("omr-instr-counts: exit code ").u64(code as u64).str("\n");
    exit(code)
}

/// Inputs of one class: 64 per ring.
const RING: usize = 64;
const DT: f64 = 1e-3;

/// The ring of the benches (`benches/src/lib.rs`): one period of eq. 35 (`x = sin(2 pi t /
/// 100)`, `y = 2 sin(2 pi t / 100)`, heading 0) with irregular tracking errors of a few cm,
/// mm/s and mrad; `err` scales the errors (0: followed exactly), `offset` moves the pose.
/// `large`: errors of 1 m, 1 m, 0.5 rad and 1 m/s instead, their signs varying (`err` > 0)
/// or all positive (`err` = 0).
fn ring<T: Real>(err: f64, large: bool, offset: f64) -> [Input<T>; RING] {
    let w = 2.0 * core::f64::consts::PI / 100.0;
    core::array::from_fn(|i| {
        let t = i as f64 * 100.0 / RING as f64;
        let (s, c) = ComplexField::sin_cos(w * t);
        let q_d = [s + offset, 2.0 * s + offset, 0.0];
        let dq_d = [w * c, 2.0 * w * c, 0.0];
        let ddq_d = [-w * w * s, -2.0 * w * w * s, 0.0];
        let a = ComplexField::sin(i as f64 * 0.7);
        let b = ComplexField::cos(i as f64 * 1.3);
        let (q, vw, om) = if large {
            // 1 m, 1 m, 0.5 rad and 1 m/s off, signs varying: ||s_b|| far above the
            // boundary layer.
            let sign = |x: f64| if x < 0.0 && err > 0.0 { -1.0 } else { 1.0 };
            let (sa, sb) = (sign(a), sign(b));
            ([q_d[0] - sa, q_d[1] + sb, 0.5 * sa], [dq_d[0] + sb, dq_d[1] - sa], 0.3 * sa * sb)
        } else {
            (
                [q_d[0] - 0.02 * a * err, q_d[1] + 0.03 * b * err, 0.01 * (a - b) * err],
                [dq_d[0] + 0.01 * b * err, dq_d[1] - 0.015 * a * err],
                0.005 * a * b * err,
            )
        };
        let (sp, cp) = ComplexField::sin_cos(q[2]);
        // The measured world velocity, expressed in the body frame.
        let v = [cp * vw[0] + sp * vw[1], cp * vw[1] - sp * vw[0], om];
        let v3 = |x: [f64; 3]| Vector3::new(T::of(x[0]), T::of(x[1]), T::of(x[2]));
        Input { q: v3(q), v: v3(v), q_d: v3(q_d), dq_d: v3(dq_d), ddq_d: v3(ddq_d) }
    })
}

fn paper<T: Real>() -> Config<T> {
    Config { seed: 7, ..Config::paper() }
}

fn dormant<T: Real>() -> Config<T> {
    Config { dormancy: Some(Dormancy::default()), ..paper() }
}

/// One probe line, printed after the call.
fn line(out: &mut Out, inst: &str, class: &str, awake: usize, faults: Faults) {
    out.str("probe ").str(inst).str(" ").str(class).str(" ").u64(awake as u64);
    out.str(" ").u64(u64::from(faults.bits())).str("\n");
}

/// Probes `n` steps of `inputs` (cyclically), each on its own; `check` must hold for every
/// output. Returns the failed-check bit.
fn steps<T: Real, const K: usize>(
    c: &mut Controller<T, K>,
    inputs: &[Input<T>],
    dt: T,
    (inst, class): (&str, &str),
    out: &mut Out,
    check: &dyn Fn(&Controller<T, K>, &Output<T>) -> bool,
) -> i32 {
    let mut ok = true;
    for input in inputs {
        let mut res = None;
        omr_probe(&mut || res = Some(c.step(black_box(input), black_box(dt))));
        let Some(o) = res else { return MISLABELLED };
        line(out, inst, class, o.awake, o.faults);
        ok &= check(c, &o);
    }
    if ok {
        0
    } else {
        out.str("FAILED ").str(inst).str(" ").str(class).str(": not what the class claims\n");
        MISLABELLED
    }
}

fn run<T: Real, const K: usize>(c: &mut Controller<T, K>, inputs: &[Input<T>], n: usize) {
    for k in 0..n {
        if let Some(i) = inputs.get(k % inputs.len().max(1)) {
            c.step(i, T::of(DT));
        }
    }
}

fn instantiation<T: Real, const K: usize>(inst: &str, out: &mut Out) -> i32 {
    let t = T::of;
    let dt = t(DT);
    let mut code = 0;
    let Ok(mut warm) = Controller::<T, K>::new(paper()) else { return MISLABELLED };
    let nominal = ring::<T>(1.0, false, 0.0);
    run(&mut warm, &nominal, 1000);
    let plain = |_: &Controller<T, K>, o: &Output<T>| o.faults.is_empty();

    let mut c = warm.clone();
    code |= steps(&mut c, &nominal, dt, (inst, "nominal"), out, &plain);

    let mut c = warm.clone();
    let exact = ring::<T>(0.0, false, 0.0);
    let zero = |_: &Controller<T, K>, o: &Output<T>| {
        o.faults.is_empty() && o.s == Vector3::zeros() && o.robust == Vector3::zeros()
    };
    code |= steps(&mut c, &exact, dt, (inst, "zero-error"), out, &zero);

    let mut c = warm.clone();
    let large = ring::<T>(1.0, true, 0.0);
    let cfg = paper::<T>();
    let bound = cfg.eps_n + cfg.d_b;
    let saturated = move |_: &Controller<T, K>, o: &Output<T>| {
        o.faults.is_empty() && o.s_b.norm() > cfg.boundary_layer && (o.robust.norm() - bound).abs() <= bound * t(1e-4)
    };
    code |= steps(&mut c, &large, dt, (inst, "large-error"), out, &saturated);

    let mut c = warm.clone();
    let mut nan = nominal;
    for i in nan.iter_mut() {
        i.q[0] = t(f64::NAN);
    }
    let refused = |_: &Controller<T, K>, o: &Output<T>| o.faults == Faults::INPUT_NOT_FINITE | Faults::REJECTED;
    code |= steps(&mut c, &nan, dt, (inst, "nan-refused"), out, &refused);

    let mut c = warm.clone();
    let dt_max = cfg.dt_max;
    let clamped = move |_: &Controller<T, K>, o: &Output<T>| o.faults == Faults::DT_ABOVE_MAX && o.dt_used == dt_max;
    code |= steps(&mut c, &nominal, dt_max * t(10.0), (inst, "dt-clamped"), out, &clamped);

    // Projection: `w_max` at half the warmed-up norm, reached during a warm-up on large
    // errors of one sign (whose updates push outward every step), measured on them too.
    let w_max = warm.weight_norm() * t(0.5);
    match Controller::<T, K>::new(Config { w_max, ..paper() }) {
        Ok(mut c) => {
            let push = ring::<T>(0.0, true, 0.0);
            run(&mut c, &push, 1000);
            let projected = |_: &Controller<T, K>, o: &Output<T>| o.faults == Faults::WEIGHT_BOUND;
            code |= steps(&mut c, &push, dt, (inst, "projection"), out, &projected);
        }
        Err(_) => code |= MISLABELLED,
    }

    // Dormancy. Far from every center (the centers lie in [-1, 1]^12, the pose 10 m away)
    // with the reference followed exactly: nothing near, `||s|| = 0` below `s_floor`, so
    // no placement either.
    let far = ring::<T>(0.0, false, 10.0);
    let Ok(fresh) = Controller::<T, K>::new(dormant()) else { return code | MISLABELLED };
    let mut asleep = fresh.clone();
    run(&mut asleep, &far, 600);
    let mut c = asleep.clone();
    let none = |_: &Controller<T, K>, o: &Output<T>| o.faults.is_empty() && o.awake == 0;
    code |= steps(&mut c, &far, dt, (inst, "dormancy-asleep"), out, &none);

    let mut c = fresh.clone();
    run(&mut c, &nominal, 400);
    let all = |_: &Controller<T, K>, o: &Output<T>| o.faults.is_empty() && o.awake == K;
    code |= steps(&mut c, &nominal, dt, (inst, "dormancy-awake"), out, &all);

    // Every neuron near: widths of 20 (the centers lie in [-1, 1]^12, so `d^2 / (2
    // sigma^2)` is at most 48 / 800 and every `phi` at least 0.94, above the activation
    // threshold): every block's rows near and stamped, checked after every step.
    let wide = Config { width: t(20.0), ..dormant() };
    let Ok(mut c) = Controller::<T, K>::new(wide) else { return code | MISLABELLED };
    run(&mut c, &nominal, 400);
    let thr = Dormancy::<T>::default().activation_threshold;
    let near = move |c: &Controller<T, K>, o: &Output<T>| {
        o.faults.is_empty() && o.awake == K && c.phi().iter().all(|&p| p >= thr)
    };
    code |= steps(&mut c, &nominal, dt, (inst, "every-near"), out, &near);

    // Wake-up bursts: from all asleep, back near the centers with a large error.
    let burst = ring::<T>(1.0, true, 0.0);
    let mut woke = true;
    for input in burst.iter().step_by(RING / 8) {
        let mut c = asleep.clone();
        let mut res = None;
        omr_probe(&mut || res = Some(c.step(black_box(input), black_box(dt))));
        let Some(o) = res else { return code | MISLABELLED };
        line(out, inst, "wake-burst", o.awake, o.faults);
        woke &= o.faults.is_empty() && o.awake >= 1;
    }
    if !woke {
        out.str("FAILED ").str(inst).str(" wake-burst: nothing woke\n");
        code |= MISLABELLED;
    }

    // Sleep burst: all awake and far until just before `sleep_after`, then step by step.
    let mut c = fresh.clone();
    run(&mut c, &far, 488);
    let before = c.awake();
    let mut after = before;
    for input in far.iter().take(24) {
        let mut res = None;
        omr_probe(&mut || res = Some(c.step(black_box(input), black_box(dt))));
        let Some(o) = res else { return code | MISLABELLED };
        line(out, inst, "sleep-burst", o.awake, o.faults);
        after = after.min(o.awake);
    }
    if !(before == K && after == 0) {
        out.str("FAILED ").str(inst).str(" sleep-burst: awake ").u64(before as u64).str(" -> ");
        out.u64(after as u64).str("\n");
        code |= MISLABELLED;
    }

    // Save and load of the warmed-up state.
    static mut STATE: [u8; STATE_MAX] = [0; STATE_MAX];
    // SAFETY: the only reference to `STATE` while it lives, on the only thread.
    let buf = unsafe { &mut *core::ptr::addr_of_mut!(STATE) };
    let mut saved = None;
    omr_probe(&mut || saved = Some(warm.save(black_box(&mut *buf))));
    line(out, inst, "save", warm.awake(), Faults::empty());
    let Some(Ok(n)) = saved else { return code | MISLABELLED };
    let Ok(mut into) = Controller::<T, K>::new(paper()) else { return code | MISLABELLED };
    let bytes = buf.get(..n).unwrap_or(&[]);
    let mut loaded = None;
    omr_probe(&mut || loaded = Some(into.load(black_box(bytes))));
    line(out, inst, "load", into.awake(), Faults::empty());
    if loaded != Some(Ok(())) || into.weights() != warm.weights() {
        out.str("FAILED ").str(inst).str(" load\n");
        code |= MISLABELLED;
    }
    code
}
