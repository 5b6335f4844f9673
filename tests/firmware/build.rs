//! Every binary of this crate is firmware-shaped: its own `_start` (no C start files) and
//! a static link (no dynamic loader, no C library).
fn main() {
    println!("cargo:rustc-link-arg-bins=-nostartfiles");
    println!("cargo:rustc-link-arg-bins=-static");
}
