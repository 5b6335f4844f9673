//! The firmware link proof for `f64` (`check.rs` holds the checks; `rt.rs` the bare
//! runtime).

#![no_std]
#![no_main]

#[path = "rt.rs"]
mod rt;

#[path = "check.rs"]
mod check;

extern "C" fn firmware_main() -> ! {
    check::run::<f64>()
}
