//! The link proof has teeth: this small firmware-shaped binary holds one panic site the
//! optimizer cannot remove, so its plain build must fail to link on the panic handler's
//! undefined symbol, and its `diagnose-panics` build must link and name that site, and no
//! other (`tests/tests/it/firmware.rs`, `firmware_panic_proof_catches_a_panic_site`).
//!
//! It runs one `f32`, `K` = 25 controller step on inputs the optimizer cannot see beside
//! the site, so that the diagnosis walks a binary in which omr-core's code is linked too.
//! Its own binary rather than a feature of the check's binaries: their fat-LTO builds of
//! every instantiation take minutes, this one seconds, and what it shows (an undefined
//! symbol fails the link, the walk names the function) does not depend on the size of the
//! binary.

#![no_std]
#![no_main]

#[path = "rt.rs"]
mod rt;

use core::hint::black_box;

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Input};
use rt::{Out, exit};

extern "C" fn firmware_main() -> ! {
    let mut code = 0;
    match Controller::<f32, 25>::new(black_box(Config::paper())) {
        Ok(mut ctrl) => {
            let x = black_box(0.1f32);
            let input = Input {
                q: Vector3::new(x, -x, 0.0),
                v: Vector3::zeros(),
                q_d: Vector3::zeros(),
                dq_d: Vector3::zeros(),
                ddq_d: Vector3::zeros(),
            };
            let out = ctrl.step(&input, black_box(0.001));
            if !out.tau.iter().all(|t| t.is_finite()) {
                code |= 2;
            }
        }
        Err(_) => code |= 1,
    }
    code |= deliberate_panic_site(black_box(3));
    Out.str("omr-panic-teeth: exit code ").u64(code as u64).str("\n");
    exit(code)
}

/// An indexing whose index the optimizer cannot see: a panic path it cannot remove. The
/// plain build must fail to link, and the diagnosis must name this function.
#[inline(never)]
fn deliberate_panic_site(i: usize) -> i32 {
    let table = black_box([0i32, 0, 0, 0]);
    table[i]
}
