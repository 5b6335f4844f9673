//! Firmware-shaped link proof for omr-core: no heap, and no panic. The body of the two
//! binaries `omr-firmware-check-f32` and `omr-firmware-check-f64` (`check_f32.rs`,
//! `check_f64.rs`: one per scalar type, so that their fat-LTO builds, single-threaded each,
//! run side by side).
//!
//! No `std`, no `main`, no C runtime start files, no global allocator, `panic = "abort"`,
//! and a panic handler that calls a symbol defined nowhere (`rt`): a binary links only
//! if the optimizer removed every panic path from everything it calls. `_start` calls
//! every public entry point of omr-core with inputs behind [`black_box`] (nothing is
//! constant-folded), for its scalar type at `K` = 25, 100 and 400, each with four
//! configs (the paper's; PD assist on; dormancy on; [`Config::improved`], which has both,
//! the divergence monitor and the prior leak):
//!
//! - `Controller::new`, `init_in` (in place: the same state as `new`'s, and a refused
//!   config reported), `from_prior`, a closed loop of `step` and `step_with_wheels` on a
//!   toy rigid-body plant (through a mecanum [`WheelLayout`]), a NaN step and a `dt = 0`
//!   step (refused, weights bit-identical), a `dt` above `dt_max` (clamped),
//!   `step_with_model` with a model wrench and with a NaN one (refused, weights kept);
//! - `save` into a `static` buffer and `load` into a fresh controller (stepping
//!   identically after), a corrupt copy refused with the state kept;
//! - the setters (`set_centers`, `set_widths`, `set_weights`, each once accepted and once
//!   refused), `reset` (stepping bit-identically to a fresh controller after) and
//!   `reset_to_prior`;
//! - [`omr_core::fit`] with random centers and fixed widths, and with k-means++ and
//!   nearest-center widths, on a `static` scratch buffer;
//! - per scalar type, the wheel layouts (`mecanum`, `omni`, `new`, `with_available`) and
//!   their maps (`allocate`, `wrench`, `wheel_speeds`, `body_velocity`), and
//!   [`integrate_pose`];
//! - per scalar type, the wheel monitor ([`WheelMonitor`]: `new`, `probe` (invisible to the
//!   body, off once a wheel is found), `update` until it finds a dead wheel 1, `skip`,
//!   `reset`, `clear`, `save`, `load`, a corrupt copy refused).
//!
//! It prints a short summary, the stack high-water mark of `new`, `init_in`, `step`,
//! `step_with_wheels`, `save` and `load` per instantiation (measured on a painted stack,
//! `rt::stack`), and exits through the Linux `exit_group` syscall with a code that is 0
//! only if every check held (see [`fail`]).
//!
//! Built by `tests/tests/it/firmware.rs` with
//! `cargo build --release --manifest-path tests/firmware/Cargo.toml --bin
//! omr-firmware-check-f32 --bin omr-firmware-check-f64` (`build.rs` passes the linker
//! `-nostartfiles -static` for every binary of the crate). If anything in omr-core used `alloc`,
//! the link would fail with "no global memory allocator found"; if a panic path survived,
//! with "undefined reference to `omr_panic_path_survives_in_link`".
//!
//! Feature `diagnose-panics` defines that symbol (so the binary links and its panic sites
//! can be listed). That the proof catches a panic site is shown on a small binary of its
//! own, `omr-panic-teeth` (`src/teeth.rs`).
//!
//! Only x86_64 Linux is supported (the syscalls and the entry point are written for it).

use core::hint::black_box;
use core::mem::MaybeUninit;

use crate::rt::{Out, exit, stack};
use omr_core::fit::{CenterInit, FitOptions, WidthInit, fit, scratch_len};
use omr_core::nalgebra::{SMatrix, SVector, Vector3};
use omr_core::{
    Config, Controller, Dormancy, Faults, INPUTS, Input, MonitorConfig, PdAssist, PersistError, Real, WheelLayout,
    WheelMonitor, integrate_pose,
};

/// Exit-code bits: each names a check that failed. 0 means all passed.
mod fail {
    /// `Controller::new`, `init_in` or `from_prior` refused a valid config, or `init_in`
    /// built a different controller than `new`, or accepted an invalid config.
    pub const CONSTRUCT: i32 = 1 << 0;
    /// A closed-loop step produced a non-finite `tau`, or was flagged.
    pub const TAU_NOT_FINITE: i32 = 1 << 1;
    /// The closed loop did not reduce the tracking error, or the weights did not adapt.
    pub const NO_TRACKING: i32 = 1 << 2;
    /// The NaN-input step was not rejected with a zero wrench and `INPUT_NOT_FINITE`.
    pub const NAN_ACCEPTED: i32 = 1 << 3;
    /// The `dt = 0` step was not rejected with a zero wrench and `DT_NOT_POSITIVE`, or
    /// a `dt` above `dt_max` was not clamped.
    pub const DT_ZERO_ACCEPTED: i32 = 1 << 4;
    /// A rejected step changed the weights; or a saved state did not load back into a
    /// fresh controller, or the loaded one stepped differently, or a corrupt copy was
    /// accepted or changed the state; or a setter or reset misbehaved.
    pub const STATE_CHANGED: i32 = 1 << 5;
    /// The offline fit failed or did not reduce the error, or a wheel layout or map was
    /// wrong.
    pub const FIT_OR_WHEELS: i32 = 1 << 6;
    /// The panic handler ran (only possible in a `diagnose-panics` build).
    #[allow(dead_code)]
    pub const PANICKED: i32 = crate::rt::PANICKED;
}

/// Buffers firmware would keep in static memory, sized for the largest instantiation.
const STATE_MAX: usize = Controller::<f64, 400>::STATE_BYTES;
const SCRATCH_MAX: usize = scratch_len(400);

/// What the check needs of a scalar type beyond [`Real`]: its name and a `static` scratch
/// buffer for the offline fit.
pub trait Checked: Real {
    /// `"f32"` or `"f64"`, as the output names the instantiations.
    const NAME: &'static str;
    /// The fit's scratch buffer, sized for the largest `K` (taken once per run).
    fn scratch() -> &'static mut [Self];
}

impl Checked for f32 {
    const NAME: &'static str = "f32";
    fn scratch() -> &'static mut [f32] {
        static mut SCRATCH: [f32; SCRATCH_MAX] = [0.0; SCRATCH_MAX];
        // SAFETY: called once, by `run`, on the only thread: the only reference.
        unsafe { &mut *core::ptr::addr_of_mut!(SCRATCH) }
    }
}

impl Checked for f64 {
    const NAME: &'static str = "f64";
    fn scratch() -> &'static mut [f64] {
        static mut SCRATCH: [f64; SCRATCH_MAX] = [0.0; SCRATCH_MAX];
        // SAFETY: as for `f32`.
        unsafe { &mut *core::ptr::addr_of_mut!(SCRATCH) }
    }
}

/// Every check for scalar `T` at `K` = 25, 100 and 400; prints the summary and exits with
/// the failed-check bits.
pub fn run<T: Checked>() -> ! {
    let mut out = Out;
    // SAFETY: the only reference to this static, made once, on the only thread.
    let state = unsafe { &mut *core::ptr::addr_of_mut!(STATE) };
    static mut STATE: [u8; STATE_MAX] = [0; STATE_MAX];

    let mut code = 0;
    code |= wheels::<T>(&mut out);
    code |= monitor::<T>(&mut out);
    code |= instantiation::<T, 25>("K = 25", state, &mut out);
    code |= instantiation::<T, 100>("K = 100", state, &mut out);
    code |= instantiation::<T, 400>("K = 400", state, &mut out);
    let scratch = T::scratch();
    code |= offline_fit::<T, 25>(scratch, &mut out);
    code |= offline_fit::<T, 100>(scratch, &mut out);
    code |= offline_fit::<T, 400>(scratch, &mut out);

    out.str("omr-firmware-check: ").str(T::NAME).str(" exit code ").u64(code as u64).str("\n");
    exit(code)
}

/// The four configs every instantiation runs: the paper's, PD assist, dormancy, improved.
fn configs<T: Real>() -> [(&'static str, Config<T>); 4] {
    let paper = Config::<T>::paper();
    let pd = Config { pd: Some(PdAssist::default()), ..paper };
    let dormancy = Config { dormancy: Some(Dormancy::default()), ..paper };
    [("paper", paper), ("pd", pd), ("dormancy", dormancy), ("improved", Config::improved())]
}

/// Stack high-water marks of one instantiation's entry points, bytes (max over configs).
#[derive(Default)]
struct Stack {
    new: usize,
    init_in: usize,
    step: usize,
    step_wheels: usize,
    save: usize,
    load: usize,
}

/// Everything for one `(T, K)`. Returns the failed-check bits.
fn instantiation<T: Checked, const K: usize>(k: &str, state: &mut [u8], out: &mut Stdout) -> i32 {
    let mut code = 0;
    let mut hw = Stack::default();
    for (cname, cfg) in configs::<T>() {
        let cfg = black_box(cfg);
        stack::paint();
        let mut built = None;
        stack::run(&mut || built = Some(Controller::<T, K>::new(cfg)));
        hw.new = hw.new.max(stack::high_water());
        let Some(Ok(mut c)) = built else {
            code |= fail::CONSTRUCT;
            continue;
        };
        // In place, into storage on the caller's stack: measured on its own, then made again
        // to compare with `new`'s.
        let mut slot = MaybeUninit::<Controller<T, K>>::uninit();
        stack::paint();
        stack::run(&mut || {
            black_box(Controller::<T, K>::init_in(&mut slot, cfg).is_ok());
        });
        hw.init_in = hw.init_in.max(stack::high_water());
        code |= in_place(&mut slot, cfg, &c, state);
        let mut bits = exercise(&mut c, &mut hw);
        bits |= persistence(&mut c, state, &mut hw);
        let (w_norm, awake) = (c.weight_norm(), c.awake());
        // The adapted network as a prior (with dormancy its trained rows move first, so
        // compare norms, which only the summation order can change).
        match Controller::<T, K>::from_prior(cfg, black_box(c.network().clone())) {
            Ok(p) if (p.weight_norm() - w_norm).abs() <= w_norm * T::of(1e-4) => {}
            _ => bits |= fail::CONSTRUCT,
        }
        bits |= setters_and_reset(&mut c);
        out.str("omr-firmware-check: ").str(T::NAME).str(", ").str(k).str(", ").str(cname);
        out.str(": ||W|| = ").fixed(w_norm.to_f64(), 4).str(", awake ").u64(awake as u64);
        out.str(", checks ").hex8(bits as u8).str("\n");
        code |= bits;
    }
    out.str("omr-firmware-check: stack ").str(T::NAME).str(", ").str(k).str(": new ").u64(hw.new as u64);
    out.str(" B, init_in ").u64(hw.init_in as u64);
    out.str(" B, step ").u64(hw.step as u64).str(" B, step_with_wheels ").u64(hw.step_wheels as u64);
    out.str(" B, save ").u64(hw.save as u64).str(" B, load ").u64(hw.load as u64).str(" B\n");
    code
}

/// `init_in` into `slot` builds what `new` built (`made`): the same saved state byte for
/// byte and the same outputs over a few steps; a refused config is reported with its
/// field. Returns the failed-check bits.
fn in_place<T: Real, const K: usize>(
    slot: &mut MaybeUninit<Controller<T, K>>,
    cfg: Config<T>,
    made: &Controller<T, K>,
    buf: &mut [u8],
) -> i32 {
    let mut bad = cfg;
    bad.width = T::zero();
    if !matches!(
        Controller::<T, K>::init_in(slot, black_box(bad)),
        Err(omr_core::ConfigError::NotPositive { field: "width" })
    ) {
        return fail::CONSTRUCT;
    }
    let Ok(a) = Controller::<T, K>::init_in(slot, cfg) else { return fail::CONSTRUCT };
    let mut b = made.clone();
    let half = buf.len() / 2;
    let (x, y) = buf.split_at_mut(half);
    // Too small for the largest instantiation's two states: compare in halves of the state.
    let n = Controller::<T, K>::STATE_BYTES;
    let mut code = 0;
    if n <= half {
        match (a.save(&mut *x), b.save(&mut *y)) {
            (Ok(p), Ok(q)) if p == q && x.get(..p) == y.get(..q) => {}
            _ => code |= fail::CONSTRUCT,
        }
    } else {
        let crc = |c: &Controller<T, K>, buf: &mut [u8]| c.save(buf).ok().map(|n| fnv(buf.get(..n).unwrap_or(&[])));
        let ca = crc(a, &mut *buf);
        if ca.is_none() || ca != crc(&b, &mut *buf) {
            code |= fail::CONSTRUCT;
        }
    }
    let mut input = Input::zeros();
    input.q_d[0] = T::of(0.05);
    input.dq_d[1] = T::of(0.1);
    for _ in 0..5 {
        if a.step(&black_box(input), T::of(0.001)) != b.step(&input, T::of(0.001)) {
            code |= fail::CONSTRUCT;
        }
    }
    code
}

/// FNV-1a of `bytes`.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3))
}

/// Closed loop, then the faulty steps. Returns the failed-check bits.
fn exercise<T: Real, const K: usize>(ctrl: &mut Controller<T, K>, hw: &mut Stack) -> i32 {
    let t = T::of;
    let mut code = 0;

    // Toy plant: a rigid body of mass 10 kg and inertia 1 kg m^2 with viscous friction,
    // body-frame velocity, explicit Euler at 1 ms. Starts off the reference.
    let (mass, inertia, friction) = (t(10.0), t(1.0), t(2.0));
    let dt = t(0.001);
    let mut q = Vector3::new(t(0.1), t(-0.1), t(0.05));
    let mut v = Vector3::<T>::zeros();
    let mut e0 = T::zero();
    let mut e_end = T::zero();
    let Ok(wheels) = WheelLayout::<T, 4>::mecanum(t(0.228), t(0.158), t(0.0475), t(30.0)) else {
        return fail::FIT_OR_WHEELS;
    };
    let steps = 3000;
    stack::paint();
    let mut step_hw = 0;
    for k in 0..steps {
        let time = t(k as f64 * 0.001);
        // A circle of radius 0.5 m, period 10 s, heading turning slowly.
        let w = t(2.0 * core::f64::consts::PI / 10.0);
        let (sn, cs) = (w * time).sin_cos();
        let r = t(0.5);
        let input = Input {
            q,
            v,
            q_d: Vector3::new(r * cs - r, r * sn, t(0.1) * time),
            dq_d: Vector3::new(-r * w * sn, r * w * cs, t(0.1)),
            ddq_d: Vector3::new(-r * w * w * cs, -r * w * w * sn, T::zero()),
        };
        let input = black_box(input);
        // The first half with `step`, the second through the wheel allocation (and its
        // anti-windup memory); neurons fall asleep (and wake) in both halves.
        let mut res = None;
        if k < steps / 2 {
            stack::run(&mut || res = Some(ctrl.step(&input, black_box(dt))));
        } else {
            if k == steps / 2 {
                step_hw = stack::high_water();
                stack::paint();
            }
            stack::run(&mut || res = Some(ctrl.step_with_wheels(&input, black_box(dt), &wheels).0));
        }
        let Some(o) = res else { return fail::TAU_NOT_FINITE };
        if !o.tau.iter().all(|x| x.is_finite()) || o.faults.is_rejected() {
            code |= fail::TAU_NOT_FINITE;
            break;
        }
        let en = o.e.norm();
        if k == 0 {
            e0 = en;
        }
        e_end = en;
        // The wrench the wheels can produce (saturation keeps its direction).
        let tau = wheels.allocate(&o.tau).wrench;

        // Plant: m dv = F - c v (linear), I dw = Mz - c w; rotation rate couples the
        // body-frame velocity (dv = -w x v + ...).
        let (vx, vy, om) = (v[0], v[1], v[2]);
        let acc = Vector3::new(
            (tau[0] - friction * vx) / mass + om * vy,
            (tau[1] - friction * vy) / mass - om * vx,
            (tau[2] - friction * om) / inertia,
        );
        let (s, c) = q[2].sin_cos();
        q += Vector3::new(c * vx - s * vy, s * vx + c * vy, om) * dt;
        v += acc * dt;
    }
    // The high-water marks of each half.
    hw.step = hw.step.max(step_hw);
    hw.step_wheels = hw.step_wheels.max(stack::high_water());
    let w_norm = ctrl.weight_norm();
    if !(e_end < e0 && w_norm > T::zero() && w_norm.is_finite()) {
        code |= fail::NO_TRACKING;
    }

    // A NaN in the measured pose: refused, zero wrench, weights bit-identical.
    let before = *ctrl.weights();
    let mut bad = Input::zeros();
    bad.q[0] = t(f64::NAN);
    let o = ctrl.step(&black_box(bad), black_box(dt));
    if !(o.faults.contains(Faults::INPUT_NOT_FINITE | Faults::REJECTED) && o.tau == Vector3::zeros()) {
        code |= fail::NAN_ACCEPTED;
    }
    // dt = 0: refused likewise.
    let o = ctrl.step(&black_box(Input::zeros()), black_box(T::zero()));
    if !(o.faults.contains(Faults::DT_NOT_POSITIVE | Faults::REJECTED) && o.tau == Vector3::zeros()) {
        code |= fail::DT_ZERO_ACCEPTED;
    }
    if !same(ctrl.weights().as_slice(), before.as_slice()) {
        code |= fail::STATE_CHANGED;
    }
    // dt far above dt_max: clamped (the paper's config clamps).
    let cfg = *ctrl.config();
    let o = ctrl.step(&black_box(Input::zeros()), black_box(cfg.dt_max * t(10.0)));
    if !(o.faults.contains(Faults::DT_ABOVE_MAX) && !o.faults.is_rejected() && o.dt_used == cfg.dt_max) {
        code |= fail::DT_ZERO_ACCEPTED;
    }
    // `step_with_model`: the model wrench (here a function of `v_r` the optimizer cannot
    // see) is added to the wrench; a non-finite one is refused with the weights kept.
    let gain = black_box(t(0.5));
    let (o, _) = ctrl.step_with_model(&black_box(Input::zeros()), black_box(dt), &wheels, |tr| {
        tr.v_r * gain + Vector3::new(gain, T::zero(), T::zero())
    });
    if !(o.model == Vector3::new(gain, T::zero(), T::zero())
        && !o.faults.is_rejected()
        && o.tau.iter().all(|x| x.is_finite()))
    {
        code |= fail::TAU_NOT_FINITE;
    }
    let before = *ctrl.weights();
    let nan = black_box(t(f64::NAN));
    let (o, a) = ctrl.step_with_model(&black_box(Input::zeros()), black_box(dt), &wheels, |tr| tr.v_r * nan);
    if !(o.faults.contains(Faults::INPUT_NOT_FINITE | Faults::REJECTED) && a.torques.iter().all(|x| *x == T::zero())) {
        code |= fail::NAN_ACCEPTED;
    }
    if !same(ctrl.weights().as_slice(), before.as_slice()) {
        code |= fail::STATE_CHANGED;
    }
    code
}

fn same<T: Real>(a: &[T], b: &[T]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_f64().to_bits() == y.to_f64().to_bits())
}

/// Saves `ctrl`'s adapted state into `buf`, loads it into a fresh controller of the same
/// config, checks that both then step bit-identically, and that a copy with one bit
/// flipped is refused with the state kept. Returns the failed-check bits.
fn persistence<T: Real, const K: usize>(ctrl: &mut Controller<T, K>, buf: &mut [u8], hw: &mut Stack) -> i32 {
    let mut saved = None;
    stack::paint();
    stack::run(&mut || saved = Some(ctrl.save(black_box(&mut *buf))));
    hw.save = hw.save.max(stack::high_water());
    let Some(Ok(n)) = saved else { return fail::STATE_CHANGED };
    let Ok(mut fresh) = Controller::<T, K>::new(*ctrl.config()) else { return fail::CONSTRUCT };
    let Some(bytes) = buf.get(..n) else { return fail::STATE_CHANGED };
    let mut loaded = None;
    stack::paint();
    stack::run(&mut || loaded = Some(fresh.load(black_box(bytes))));
    hw.load = hw.load.max(stack::high_water());
    if loaded != Some(Ok(())) {
        return fail::STATE_CHANGED;
    }
    let mut code = 0;
    let mut input = Input::zeros();
    input.q_d[0] = T::of(0.05);
    input.dq_d[1] = T::of(0.1);
    for _ in 0..10 {
        let (a, b) = (ctrl.step(&input, T::of(0.001)), fresh.step(&input, T::of(0.001)));
        if a != b || a.faults.is_rejected() {
            code |= fail::STATE_CHANGED;
        }
    }
    // One bit flipped: a CRC mismatch, and the state as it was.
    let Ok(n) = ctrl.save(&mut *buf) else { return fail::STATE_CHANGED };
    if let Some(b) = buf.get_mut(n / 2) {
        *b ^= 0x10;
    }
    let before = *fresh.weights();
    if !matches!(fresh.load(black_box(buf.get(..n).unwrap_or(&[]))), Err(PersistError::BadCrc { .. })) {
        code |= fail::STATE_CHANGED;
    }
    if !same(fresh.weights().as_slice(), before.as_slice()) {
        code |= fail::STATE_CHANGED;
    }
    code
}

/// The setters, each once refused (state kept) and once accepted, then `reset_to_prior`
/// and `reset` (after which the controller steps bit-identically to a fresh one).
fn setters_and_reset<T: Real, const K: usize>(c: &mut Controller<T, K>) -> i32 {
    let mut code = 0;
    let nan = T::of(f64::NAN);
    let before = *c.weights();

    let mut centers: SMatrix<T, K, INPUTS> = *c.centers();
    centers[(K / 2, 7)] = nan;
    let refused = c.set_centers(&black_box(centers)).is_err();
    let kept = c.centers().iter().all(|x| x.is_finite());
    let accepted = c.set_centers(&black_box(*c.centers())).is_ok();
    code |= if refused && kept && accepted { 0 } else { fail::STATE_CHANGED };

    let mut widths: SVector<T, K> = *c.widths();
    widths[K - 1] = T::zero();
    let refused = c.set_widths(&black_box(widths)).is_err();
    let accepted = c.set_widths(&black_box(*c.widths())).is_ok();
    code |= if refused && accepted && c.widths().iter().all(|&w| w > T::zero()) { 0 } else { fail::STATE_CHANGED };

    let mut weights = before;
    weights[(0, 2)] = nan;
    let refused = c.set_weights(&black_box(weights)).is_err() && same(c.weights().as_slice(), before.as_slice());
    let half = before * T::of(0.5);
    let accepted = c.set_weights(&black_box(half)).is_ok() && same(c.weights().as_slice(), half.as_slice());
    code |= if refused && accepted { 0 } else { fail::STATE_CHANGED };

    c.reset_to_prior();
    let zero_weights = c.weights().iter().all(|&w| w == T::zero());
    c.reset();
    let Ok(mut fresh) = Controller::<T, K>::new(*c.config()) else { return fail::CONSTRUCT };
    let mut input = Input::zeros();
    input.q_d[1] = T::of(0.2);
    input.dq_d[0] = T::of(0.3);
    let mut agree = zero_weights;
    for _ in 0..5 {
        let (a, b) = (c.step(&black_box(input), T::of(0.001)), fresh.step(&input, T::of(0.001)));
        agree &= a == b;
    }
    code | if agree { 0 } else { fail::STATE_CHANGED }
}

/// Fits a `K`-neuron network offline to a linear inverse-dynamics model on 64 samples,
/// twice: random centers with fixed widths, then k-means++ with nearest-center widths.
fn offline_fit<T: Real, const K: usize>(scratch: &mut [T], out: &mut Stdout) -> i32 {
    const N: usize = 64;
    let t = T::of;
    let mut xs = [[T::zero(); INPUTS]; N];
    let mut ts = [[T::zero(); 3]; N];
    let mut seed = 0x2545_f491_u32;
    for (x, tau) in xs.iter_mut().zip(ts.iter_mut()) {
        for xi in x.iter_mut() {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            *xi = t((seed >> 8) as f64 / (1u32 << 24) as f64 - 0.5);
        }
        *tau = [t(10.0) * x[0] + t(2.0) * x[6], t(10.0) * x[1] + t(2.0) * x[7], x[2] + t(0.5) * x[8]];
    }
    let plain = FitOptions { max_epochs: 5, ..FitOptions::default() };
    let kmeans = FitOptions {
        centers: CenterInit::KMeansPlusPlus { seed: 7, iterations: 3 },
        widths: WidthInit::NearestCenter { factor: t(2.0) },
        ..plain
    };
    let mut code = 0;
    for (what, opts) in [("random", plain), ("k-means++", kmeans)] {
        match fit::<T, K>(black_box(&xs), &ts, &black_box(opts), scratch, |_, _| {}) {
            Ok((net, report)) => {
                let ok = report.final_error.is_finite()
                    && report.final_error <= report.least_squares_error
                    && net.weights().iter().all(|w| w.is_finite());
                out.str("omr-firmware-check: fit ").str(if T::BYTES == 4 { "f32" } else { "f64" });
                out.str(" K = ").u64(K as u64).str(" (").str(what).str(") on ").u64(N as u64).str(" samples: error ");
                out.fixed(report.least_squares_error.to_f64(), 4).str(" -> ").fixed(report.final_error.to_f64(), 4);
                out.str(" in ").u64(report.epochs as u64).str(" epochs\n");
                if !ok {
                    code |= fail::FIT_OR_WHEELS;
                }
            }
            Err(_) => code |= fail::FIT_OR_WHEELS,
        }
    }
    // Refused: too little scratch.
    if fit::<T, K>(&xs, &ts, &plain, &mut [], |_, _| {}).is_ok() {
        code |= fail::FIT_OR_WHEELS;
    }
    code
}

/// Wheel layouts and maps, and pose integration, for one scalar type.
/// The wheel monitor: `new`, `probe` (the body must not feel it), `update` over a steady
/// push with one wheel dead from 0.7 s (it must be found; the probe is then off), `skip`,
/// `clear`, `reset`, `save` and `load` (a corrupt copy refused).
#[inline(never)]
fn monitor<T: Real>(out: &mut Stdout) -> i32 {
    let t = T::of;
    let Ok(layout) = WheelLayout::<T, 4>::mecanum(t(0.25), t(0.22), t(0.0762), t(7.0)) else {
        return fail::FIT_OR_WHEELS;
    };
    let Ok(mut m) = WheelMonitor::new(black_box(MonitorConfig::new(t(90.0), t(7.0))), &layout) else {
        return fail::CONSTRUCT;
    };
    // The body decelerates by a dead wheel 1's 8 N from 0.7 s on (the deficit along b_1).
    let b1 = layout.matrix().column(1).into_owned();
    let cmd = SVector::<T, 4>::repeat(t(8.0 * 0.0762));
    let mut v = Vector3::new(t(0.3), T::zero(), T::zero());
    let probed = m.probe(&layout, &black_box(cmd));
    let felt = (layout.wrench(&probed) - layout.wrench(&cmd)).norm();
    let mut code = if probed != cmd && felt < t(1e-3) { 0 } else { fail::FIT_OR_WHEELS };
    let mut found = None;
    for k in 0..1200 {
        if k >= 700 {
            let a = Vector3::new(t(-8.0 / 90.0), t(-8.0 / 90.0), t(-8.0 * 0.47 / 7.0));
            v += a.component_mul(&b1.map(|x| x.abs())) * t(0.001);
        }
        let w = layout.wheel_speeds(&v);
        if let Some(k) = m.update(&black_box(v), &black_box(w), &black_box(cmd), black_box(t(0.001))).newly_failed {
            found = found.or(Some(k));
        }
    }
    m.skip();
    if found != Some(1) || m.probe(&layout, &black_box(cmd)) != cmd {
        code |= fail::FIT_OR_WHEELS;
    }
    static mut BUF: [u8; 512] = [0; 512];
    // SAFETY: the only reference to BUF, on the only thread.
    let buf = unsafe { &mut *core::ptr::addr_of_mut!(BUF) };
    let n = m.save(black_box(&mut buf[..])).unwrap_or(0);
    let mut fresh = m;
    fresh.reset();
    fresh.clear(black_box(9));
    if n == 0 || fresh.load(black_box(buf.get(..n).unwrap_or(&[]))).is_err() || fresh != m {
        code |= fail::STATE_CHANGED;
    }
    if let Some(b) = buf.get_mut(20) {
        *b ^= 1;
    }
    let kept = fresh;
    if fresh.load(black_box(buf.get(..n).unwrap_or(&[]))).is_ok() || fresh != kept {
        code |= fail::STATE_CHANGED;
    }
    out.str(if T::BYTES == 4 { "monitor f32: " } else { "monitor f64: " });
    match found {
        Some(k) => out.str("wheel ").u64(k as u64).str(" found, state ").u64(n as u64).str(" B\n"),
        None => out.str("no wheel found\n"),
    };
    code
}

fn wheels<T: Real>(out: &mut Stdout) -> i32 {
    let t = T::of;
    let mut ok = true;
    let tau = black_box(Vector3::new(t(12.0), t(-7.0), t(3.0)));
    let twist = black_box(Vector3::new(t(0.4), t(0.25), t(-0.7)));
    match WheelLayout::<T, 4>::mecanum(black_box(t(0.228)), t(0.158), t(0.0475), t(30.0)) {
        Ok(w) => {
            // Unsaturated: the wheels deliver the wrench; odometry inverts wheel speeds.
            let a = w.allocate(&tau);
            ok &= !a.saturated() && (w.wrench(&a.torques) - tau).norm() < t(1e-3);
            ok &= (w.body_velocity(&w.wheel_speeds(&twist)) - twist).norm() < t(1e-4);
            // One wheel lost: the other three still deliver it; two diagonal ones: refused.
            match w.with_available(black_box([true, false, true, true])) {
                Ok(w3) => ok &= (w3.wrench(&w3.allocate(&tau).torques) - tau).norm() < t(1e-3),
                Err(_) => ok = false,
            }
            ok &= w.with_available(black_box([true, false, false, true])).is_err();
        }
        Err(_) => ok = false,
    }
    let third = t(2.0 * core::f64::consts::PI / 3.0);
    match WheelLayout::<T, 3>::omni(black_box([T::zero(), third, third + third]), t(0.2), t(0.05), t(1.0)) {
        Ok(w) => {
            let big = w.allocate(&(tau * t(100.0)));
            ok &= big.saturated() && big.torques.iter().all(|x| x.abs() <= t(1.0) * (t(1.0) + T::EPS * t(4.0)));
            ok &= (w.body_velocity(&w.wheel_speeds(&twist)) - twist).norm() < t(1e-4);
            match WheelLayout::<T, 3>::new(*w.positions(), *w.drive(), w.radius(), w.torque_max()) {
                Ok(w2) => ok &= w2 == w,
                Err(_) => ok = false,
            }
        }
        Err(_) => ok = false,
    }
    ok &= WheelLayout::<T, 4>::mecanum(black_box(t(f64::NAN)), t(0.158), t(0.0475), t(30.0)).is_err();
    // A straight line, then a pure rotation: closed forms.
    let q = black_box(Vector3::new(t(1.0), t(2.0), T::zero()));
    let line = integrate_pose(&q, &Vector3::new(t(0.5), T::zero(), T::zero()), black_box(t(2.0)));
    ok &= (line - Vector3::new(t(2.0), t(2.0), T::zero())).norm() < t(1e-5);
    let spin = integrate_pose(&q, &Vector3::new(T::zero(), T::zero(), t(1.5)), black_box(t(2.0)));
    ok &= (spin - Vector3::new(t(1.0), t(2.0), t(3.0))).norm() < t(1e-5);
    out.str("omr-firmware-check: wheels ").str(if T::BYTES == 4 { "f32" } else { "f64" });
    out.str(if ok { ": layouts and maps ok\n" } else { ": FAILED\n" });
    if ok { 0 } else { fail::FIT_OR_WHEELS }
}

type Stdout = Out;
