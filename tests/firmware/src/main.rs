//! Firmware-shaped link proof for omr-core.
//!
//! No `std`, no `main`, no C runtime start files, no global allocator, `panic = "abort"`.
//! `_start` builds a `PaperController<f32>` and a `Controller<f64, 100>`, runs each in a
//! small closed loop on a toy rigid-body plant (the wrench goes through a mecanum
//! [`WheelLayout`] allocation, as on a robot), feeds each one step with a NaN input and
//! one with `dt = 0`, saves each one's adapted state into a `static` buffer and loads it
//! into a fresh controller (and refuses a corrupt copy), runs an offline fit of a network ([`omr_core::fit`]) on samples and
//! scratch space on the stack, prints a short summary and exits through the Linux
//! `exit_group` syscall with a code that is 0 only if every check held (see [`fail`]).
//!
//! Built by `tests/tests/it/firmware.rs` with
//! `cargo rustc --release --manifest-path tests/firmware/Cargo.toml --bin omr-firmware-check
//! -- -C link-arg=-nostartfiles -C link-arg=-static`. If anything in omr-core used `alloc`,
//! the link would fail with "no global memory allocator found".
//!
//! Only x86_64 Linux is supported (the syscalls and the entry point are written for it).

#![no_std]
#![no_main]

use core::fmt::{self, Write};
use core::hint::black_box;

use omr_core::fit::{FitOptions, fit, scratch_len};
use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Faults, INPUTS, Input, PaperController, PersistError, Real, WheelLayout};

/// Exit-code bits: each names a check that failed. 0 means all passed.
mod fail {
    /// `Controller::new` refused `Config::paper()`.
    pub const CONSTRUCT: i32 = 1 << 0;
    /// A closed-loop step produced a non-finite `tau`, or was flagged.
    pub const TAU_NOT_FINITE: i32 = 1 << 1;
    /// The closed loop did not reduce the tracking error, or the weights did not adapt.
    pub const NO_TRACKING: i32 = 1 << 2;
    /// The NaN-input step was not rejected with a zero wrench and `INPUT_NOT_FINITE`.
    pub const NAN_ACCEPTED: i32 = 1 << 3;
    /// The `dt = 0` step was not rejected with a zero wrench and `DT_NOT_POSITIVE`.
    pub const DT_ZERO_ACCEPTED: i32 = 1 << 4;
    /// A rejected step changed the weights; or a saved state did not load back into a
    /// fresh controller, or the loaded one stepped differently, or a corrupt copy was
    /// accepted or changed the state.
    pub const STATE_CHANGED: i32 = 1 << 5;
    /// The offline fit failed or did not reduce the error, or the wheel layout was refused.
    pub const FIT_OR_WHEELS: i32 = 1 << 6;
    /// The panic handler ran (the controller must never panic).
    pub const PANICKED: i32 = 1 << 7;
}

// The process entry point. The kernel enters with `rsp` 16-byte aligned and no return
// address; a Rust function expects `rsp + 8` aligned, so call into Rust from assembly.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
core::arch::global_asm!(
    ".globl _start",
    ".type _start, @function",
    "_start:",
    "xor ebp, ebp",
    "and rsp, -16",
    "call {main}",
    "ud2",
    main = sym firmware_main,
);

extern "C" fn firmware_main() -> ! {
    let mut code = 0;
    let mut out = Stdout;

    // The saved state's buffer, as firmware would keep it (or a flash sector's image):
    // static, sized at compile time for the larger of the two controllers.
    static mut STATE: [u8; Controller::<f64, 100>::STATE_BYTES] = [0; Controller::<f64, 100>::STATE_BYTES];
    // SAFETY: the only reference to `STATE`, made once, on the only thread.
    let state = unsafe { &mut *core::ptr::addr_of_mut!(STATE) };

    match PaperController::<f32>::new(Config::paper()) {
        Ok(mut c) => {
            code |= exercise("f32, K = 25", &mut c, &mut out);
            code |= persistence("f32, K = 25", &mut c, state, &mut out);
        }
        Err(_) => code |= fail::CONSTRUCT,
    }
    match Controller::<f64, 100>::new(Config::paper()) {
        Ok(mut c) => {
            code |= exercise("f64, K = 100", &mut c, &mut out);
            code |= persistence("f64, K = 100", &mut c, state, &mut out);
        }
        Err(_) => code |= fail::CONSTRUCT,
    }

    code |= offline_fit(&mut out);

    let _ = writeln!(out, "omr-firmware-check: exit code {code}");
    exit(code)
}

/// Closed loop, then the two faulty steps. Returns the failed-check bits.
fn exercise<T: Real, const K: usize>(name: &str, ctrl: &mut Controller<T, K>, out: &mut Stdout) -> i32 {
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
        let o = ctrl.step(&black_box(input), black_box(dt));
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
    let same = ctrl.weights().iter().zip(before.iter()).all(|(a, b)| a.to_f64().to_bits() == b.to_f64().to_bits());
    if !same {
        code |= fail::STATE_CHANGED;
    }

    let _ = writeln!(
        out,
        "omr-firmware-check: {name}: {steps} steps, |e| {:.4} -> {:.4}, ||W|| = {:.4}, checks 0x{code:02x}",
        e0.to_f64(),
        e_end.to_f64(),
        w_norm.to_f64(),
    );
    code
}

/// Saves `ctrl`'s adapted state into `buf`, loads it into a fresh controller of the same
/// config, checks that both then step bit-identically, and that a copy with one bit
/// flipped is refused with the state kept. Returns the failed-check bits.
fn persistence<T: Real, const K: usize>(
    name: &str,
    ctrl: &mut Controller<T, K>,
    buf: &mut [u8],
    out: &mut Stdout,
) -> i32 {
    let Ok(n) = ctrl.save(black_box(&mut *buf)) else { return fail::STATE_CHANGED };
    let Ok(mut fresh) = Controller::<T, K>::new(*ctrl.config()) else { return fail::CONSTRUCT };
    if fresh.load(black_box(&buf[..n])).is_err() {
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
    buf[n / 2] ^= 0x10;
    let before = *fresh.weights();
    if !matches!(fresh.load(black_box(&buf[..n])), Err(PersistError::BadCrc { .. })) {
        code |= fail::STATE_CHANGED;
    }
    let same = fresh.weights().iter().zip(before.iter()).all(|(a, b)| a.to_f64().to_bits() == b.to_f64().to_bits());
    if !same {
        code |= fail::STATE_CHANGED;
    }
    let _ = writeln!(
        out,
        "omr-firmware-check: persist {name}: {n} bytes, loaded and stepped identically, corrupt copy refused, checks 0x{code:02x}"
    );
    code
}

/// Fits a 16-neuron f32 network offline to a linear inverse-dynamics model on 64 samples,
/// everything on the stack (firmware would use a `static` scratch buffer).
fn offline_fit(out: &mut Stdout) -> i32 {
    const N: usize = 64;
    const K: usize = 16;
    let mut xs = [[0.0f32; INPUTS]; N];
    let mut ts = [[0.0f32; 3]; N];
    let mut seed = 0x2545_f491_u32;
    for (x, tau) in xs.iter_mut().zip(ts.iter_mut()) {
        for xi in x.iter_mut() {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            *xi = (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5;
        }
        *tau = [10.0 * x[0] + 2.0 * x[6], 10.0 * x[1] + 2.0 * x[7], x[2] + 0.5 * x[8]];
    }
    let mut scratch = [0.0f32; scratch_len(K)];
    let opts = FitOptions { max_epochs: 50, ..FitOptions::default() };
    match fit::<f32, K>(black_box(&xs), &ts, &opts, &mut scratch, |_, _| {}) {
        Ok((net, report)) => {
            let ok = report.final_error.is_finite()
                && report.final_error <= report.least_squares_error
                && net.weights().iter().all(|w| w.is_finite());
            let _ = writeln!(
                out,
                "omr-firmware-check: fit K = {K} on {N} samples: error {:.4} -> {:.4} in {} epochs",
                report.least_squares_error, report.final_error, report.epochs
            );
            if ok { 0 } else { fail::FIT_OR_WHEELS }
        }
        Err(_) => fail::FIT_OR_WHEELS,
    }
}

/// Writes to file descriptor 1 with the `write` syscall.
struct Stdout;

impl Write for Stdout {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let mut bytes = s.as_bytes();
        while !bytes.is_empty() {
            let n = write(1, bytes);
            if n <= 0 {
                return Err(fmt::Error);
            }
            bytes = &bytes[n as usize..];
        }
        Ok(())
    }
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn write(fd: i32, buf: &[u8]) -> isize {
    let ret: isize;
    // SAFETY: `write(fd, buf, len)` reads `len` bytes from `buf`, which is a valid slice.
    unsafe {
        core::arch::asm!(
            "syscall",
            inlateout("rax") 1isize => ret,
            in("rdi") fd as isize,
            in("rsi") buf.as_ptr(),
            in("rdx") buf.len(),
            lateout("rcx") _,
            lateout("r11") _,
            options(nostack),
        );
    }
    ret
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn exit(code: i32) -> ! {
    // SAFETY: `exit_group` (231) ends the process and does not return.
    unsafe {
        core::arch::asm!("syscall", in("rax") 231isize, in("rdi") code as isize, options(noreturn, nostack));
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    let _ = Stdout.write_str("omr-firmware-check: panicked\n");
    exit(fail::PANICKED)
}

/// The host's prebuilt `core` is compiled with unwinding and refers to this symbol even
/// under `panic = "abort"`; nothing ever calls it.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

// Firmware links no C library (rustc passes `-nodefaultlibs`), so the memory routines that
// the compiler emits calls to come from here, as they would from a board support package.
// Written with string instructions: a plain Rust loop could be turned back into a call
// to the very function it implements.

/// `memcpy`: copies `n` bytes from `src` to `dst` (non-overlapping).
///
/// # Safety
/// The C contract: both ranges valid for `n` bytes and not overlapping.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    // SAFETY: the caller guarantees the C contract; the direction flag is clear per the ABI.
    unsafe {
        core::arch::asm!(
            "rep movsb",
            inout("rcx") n => _,
            inout("rdi") dst => _,
            inout("rsi") src => _,
            options(nostack, preserves_flags),
        );
    }
    dst
}

/// `memmove`: copies `n` bytes from `src` to `dst`; the ranges may overlap.
///
/// # Safety
/// The C contract: both ranges valid for `n` bytes.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memmove(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    if (dst as usize).wrapping_sub(src as usize) >= n {
        // Forward copy is safe: dst is below src or past the end of src.
        // SAFETY: forwarded contract.
        return unsafe { memcpy(dst, src, n) };
    }
    // Backward copy, from the last byte down.
    // SAFETY: the caller guarantees the C contract; the direction flag is restored.
    unsafe {
        core::arch::asm!(
            "std",
            "rep movsb",
            "cld",
            inout("rcx") n => _,
            inout("rdi") dst.wrapping_add(n).wrapping_sub(1) => _,
            inout("rsi") src.wrapping_add(n).wrapping_sub(1) => _,
            options(nostack),
        );
    }
    dst
}

/// `memset`: fills `n` bytes at `dst` with the low byte of `c`.
///
/// # Safety
/// The C contract: the range valid for `n` bytes.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memset(dst: *mut u8, c: i32, n: usize) -> *mut u8 {
    // SAFETY: the caller guarantees the C contract; the direction flag is clear per the ABI.
    unsafe {
        core::arch::asm!(
            "rep stosb",
            inout("rcx") n => _,
            inout("rdi") dst => _,
            in("al") c as u8,
            options(nostack, preserves_flags),
        );
    }
    dst
}

/// `memcmp`: compares `n` bytes.
///
/// # Safety
/// The C contract: both ranges valid for `n` bytes.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    let mut i = 0;
    while i < n {
        // SAFETY: i < n and both ranges are valid for n bytes.
        let (x, y) = unsafe { (core::ptr::read_volatile(a.add(i)), core::ptr::read_volatile(b.add(i))) };
        if x != y {
            return i32::from(x) - i32::from(y);
        }
        i += 1;
    }
    0
}

/// `bcmp`: like `memcmp`, only equality matters.
///
/// # Safety
/// The C contract: both ranges valid for `n` bytes.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    // SAFETY: forwarded contract.
    unsafe { memcmp(a, b, n) }
}
