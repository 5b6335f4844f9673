//! C ABI for omr-core: fixed instantiations (`f32` K = 25, `f32` K = 100, `f64` K = 25, and
//! the four-wheel failure monitor in `f32` and `f64`), caller-owned storage, no allocation,
//! no unwinding across the boundary.
//!
//! The C header is `include/omr.h`, generated from these sources by cbindgen (the test
//! `tests/it/header.rs` fails when it would change; `OMR_BLESS=1 cargo test -p omr-ffi --test
//! it header` rewrites it). See `README.md` for the surface, the build for a microcontroller
//! and the memory figures.
//!
//! # Conventions of every function
//!
//! - **Total.** A null or misaligned pointer is refused with [`omr_status::OMR_BAD_POINTER`]
//!   (or, for the step functions, [`OMR_FAULT_BAD_POINTER`] with [`OMR_FAULT_REJECTED`]) and
//!   never dereferenced; a refused call changes nothing. A pointer that is non-null and
//!   aligned but does not point to what the type says (freed memory, a buffer shorter than
//!   `len`, controller storage never passed to `init`) is the caller's error and undefined,
//!   as everywhere in C.
//! - **Field names.** A refused config or wheel layout names its field through the
//!   out-parameter `const char **field` (may be `NULL` when the caller does not want it):
//!   a static NUL-terminated string such as `"pd.kp"`, written as the field is spelled in
//!   C. It is set to `NULL` when the call succeeds or was refused for another reason. No
//!   global state: every function may be called from any thread on distinct controllers.
//! - **No allocation, no panic, no unwinding.** The functions are `extern "C"`; the
//!   staticlib is built with `panic = "abort"` (the workspace's `ffi` profile), and the
//!   panic handler halts. With the `link-check` feature the handler calls a symbol that
//!   nothing defines instead, so a C program only links if no panic path survived.
//!
//! The generic `#[repr(C)]` structs below are instantiated by the functions' signatures;
//! cbindgen names each instantiation after its scalar (`omr_config<f32>` is
//! `omr_config_f32` in C).

#![no_std]
// Host test builds (cargo's dev, test and release profiles unwind) link `std` for its panic
// runtime: a `no_std` staticlib cannot be built with `panic = "unwind"`, and std's panic
// handler then stands in for the one at the end of this file. The `ffi` profile and every
// embedded target abort on panic and link no `std`.
#![allow(non_camel_case_types)]
#![warn(missing_docs)]

#[cfg(panic = "unwind")]
extern crate std;

use core::ffi::{CStr, c_char};

use omr_core::Real;
use omr_core::nalgebra::Vector3;

mod config;
mod handle;
mod instances;
mod monitor;
mod persist;
mod raw;
mod status;
mod step;
mod wheels;

pub use config::*;
pub use handle::*;
pub use instances::*;
pub use monitor::*;
pub use status::*;
pub use step::*;
pub use wheels::*;

pub(crate) fn v3<T: Real>(a: [T; 3]) -> Vector3<T> {
    Vector3::from(a)
}

pub(crate) fn a3<T: Real>(v: Vector3<T>) -> [T; 3] {
    v.into()
}

/// The library's version, `"MAJOR.MINOR.PATCH"`: a static NUL-terminated string.
#[unsafe(no_mangle)]
pub extern "C" fn omr_version() -> *const c_char {
    const V: &CStr = match CStr::from_bytes_with_nul(concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes()) {
        Ok(v) => v,
        Err(_) => c"unknown",
    };
    V.as_ptr()
}

// ---------------------------------------------------------------------------------------
// Panics
// ---------------------------------------------------------------------------------------

/// The host's prebuilt `core` (x86_64 Linux and the other targets with unwinding) is
/// compiled with `panic = "unwind"`, and its objects in the staticlib refer to this symbol
/// even though nothing here unwinds; a C program linking `libomr_ffi.a` would fail on the
/// undefined reference. Nothing ever calls it. Bare-metal targets (`target_os = "none"`,
/// `thumbv7em-none-eabihf`) ship a `core` built with `panic = "abort"` and need none.
#[cfg(all(panic = "abort", not(target_os = "none")))]
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

/// The `deliberate-panic` feature's panic path (for the link check's own test): an
/// indexing with an index from C, which the optimizer cannot prove in bounds.
#[cfg(feature = "deliberate-panic")]
#[unsafe(no_mangle)]
pub extern "C" fn omr_link_check_deliberate_panic(i: usize) -> u32 {
    const TABLE: [u32; 4] = [2, 3, 5, 7];
    TABLE[i]
}

/// No panic is meant to be reachable (omr-core's entry points are written not to panic).
/// Should one be, the staticlib halts here (a watchdog resets the board), as
/// `panic-halt` does. With the `link-check` feature it calls a symbol nothing defines
/// instead, so that the C link fails if any panic path survived the optimizer.
#[cfg(panic = "abort")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    #[cfg(feature = "link-check")]
    {
        unsafe extern "C" {
            /// Deliberately undefined: see the `link-check` feature.
            fn omr_link_check_no_panic_path() -> !;
        }
        // SAFETY: never runs; a program that could reach it does not link.
        unsafe { omr_link_check_no_panic_path() }
    }
    #[cfg(not(feature = "link-check"))]
    loop {
        core::hint::spin_loop();
    }
}
