//! Every binary of this crate is firmware-shaped: its own `_start` (no C start files) and
//! a static link (no dynamic loader, no C library).
fn main() {
    println!("cargo:rustc-link-arg-bins=-nostartfiles");
    println!("cargo:rustc-link-arg-bins=-static");
    // `-z norelro` for the binary callgrind counts (scripts/instr-counts.sh): without it
    // lld may place an empty `.relro_padding` section at the start of the next segment, and
    // valgrind 3.19 then reads no symbols ("ELF section outside all mapped regions"), so
    // that `--toggle-collect=omr_probe` never matches and nothing is counted. It changes no
    // code.
    println!("cargo:rustc-link-arg-bin=omr-instr-counts=-Wl,-z,norelro");
}
