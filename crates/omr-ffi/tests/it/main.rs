//! omr-ffi's integration tests, in one test binary (one link): the header (drift and
//! compiling as C99 / C++17), the sizes the header states, the C ABI called from Rust, the
//! C closed-loop program (hosted and freestanding) against the same loop through omr-core,
//! the C++ RAII example, and the wheel-failure monitor through the ABI against omr-core's.
//!
//! The C and C++ programs link `libomr_ffi.a` as firmware would: built by [`staticlib`]
//! with the workspace's `ffi` profile (`panic = "abort"`, fat LTO, so the crate is
//! `no_std`) in its own target directory, so that the inner cargo never waits for the
//! outer one's lock.

mod api;
mod c_program;
mod cpp_example;
mod documented_defaults;
mod header;
mod mirror;
mod monitor;
mod sizes;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, OnceLock};

/// `crates/omr-ffi`.
pub fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    crate_dir().join("..").join("..")
}

/// A scratch directory for compiled programs.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("omr-ffi").join(name);
    std::fs::create_dir_all(&dir).expect("create the scratch directory");
    dir
}

/// Which staticlib: the release one firmware links, or the same with the `link-check`
/// feature (the panic handler calls an undefined symbol: it links only without panic paths),
/// or that with the `deliberate-panic` feature too (one panic path that must be caught).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lib {
    Release,
    LinkCheck,
    Deliberate,
}

/// Builds `libomr_ffi.a` with `cargo rustc -p omr-ffi --profile ffi --lib --crate-type
/// staticlib` (once per test process and kind) and returns the path of its copy for `kind`.
pub fn staticlib(kind: Lib) -> &'static Path {
    static RELEASE: OnceLock<PathBuf> = OnceLock::new();
    static LINK_CHECK: OnceLock<PathBuf> = OnceLock::new();
    static DELIBERATE: OnceLock<PathBuf> = OnceLock::new();
    let cell = match kind {
        Lib::Release => &RELEASE,
        Lib::LinkCheck => &LINK_CHECK,
        Lib::Deliberate => &DELIBERATE,
    };
    cell.get_or_init(|| build_staticlib(kind))
}

/// The three kinds share one target directory, so that omr-core and its dependencies are
/// compiled once for the `ffi` profile; only omr-ffi itself (and its fat LTO) is built per
/// kind. Cargo writes every kind's archive to the same path, so each build is copied out
/// before the next starts.
fn build_staticlib(kind: Lib) -> PathBuf {
    static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let root = workspace_root();
    let outer = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|d| if d.is_absolute() { d } else { root.join(d) })
        .unwrap_or_else(|| root.join("target"));
    let target_dir = outer.join("ffi-staticlib");
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(&root)
        // `cargo rustc --crate-type staticlib`, not `cargo build`: cargo runs LTO only when
        // every crate type of the unit can take it, and the manifest's `rlib` cannot, so
        // `cargo build` would archive every dependency's objects as they are (panic paths,
        // `core`'s `bcmp` callers and all).
        .args(["rustc", "--profile", "ffi", "--lib", "-p", "omr-ffi", "--locked", "--crate-type", "staticlib"])
        .arg("--target-dir")
        .arg(&target_dir);
    let name = match kind {
        Lib::Release => "libomr_ffi.a",
        Lib::LinkCheck => {
            cmd.args(["--features", "link-check"]);
            "libomr_ffi-link-check.a"
        }
        Lib::Deliberate => {
            cmd.args(["--features", "link-check,deliberate-panic"]);
            "libomr_ffi-deliberate-panic.a"
        }
    };
    // Flags meant for the outer build (coverage instrumentation, a cross target) would
    // change what the C programs link against.
    for var in
        ["RUSTFLAGS", "CARGO_ENCODED_RUSTFLAGS", "CARGO_BUILD_RUSTFLAGS", "CARGO_BUILD_TARGET", "CARGO_TARGET_DIR"]
    {
        cmd.env_remove(var);
    }
    let out = cmd.output().expect("run cargo rustc for the staticlib");
    assert!(
        out.status.success(),
        "cargo rustc -p omr-ffi --profile ffi --crate-type staticlib failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let built = target_dir.join("ffi").join("libomr_ffi.a");
    assert!(built.is_file(), "cargo succeeded but {} is missing", built.display());
    let dir = target_dir.join("kinds");
    std::fs::create_dir_all(&dir).expect("create the staticlib copies' directory");
    let lib = dir.join(name);
    std::fs::copy(&built, &lib).unwrap_or_else(|e| panic!("copy {} to {}: {e}", built.display(), lib.display()));
    lib
}

/// Runs `cmd`, panicking with its output when it fails; returns its stdout.
pub fn run(cmd: &mut Command, what: &str) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{what}: could not run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{what}: {cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Warnings are errors in every C and C++ compile of these tests.
pub const STRICT: [&str; 5] = ["-Wall", "-Wextra", "-Werror", "-pedantic", "-pedantic-errors"];
