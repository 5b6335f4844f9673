//! Firmware-shaped link proof: omr-core's `step` in a `#![no_std]`, `#![no_main]` binary
//! with no global allocator, `panic = "abort"`, no C start files and no C library.
//!
//! The binary is `tests/firmware` (its own Cargo workspace). This test builds it with
//!
//! ```text
//! cargo rustc --release --manifest-path tests/firmware/Cargo.toml --bin omr-firmware-check \
//!     --target-dir target/firmware -- -C link-arg=-nostartfiles -C link-arg=-static
//! ```
//!
//! (a separate target directory, so the inner cargo never waits on the outer one's lock),
//! asserts that it linked (any use of `alloc` fails the link with "no global memory
//! allocator found"), that no allocator symbol made it in, and that running it exits with
//! 0: the closed loops (through a mecanum wheel allocation) stayed finite and tracked, the
//! NaN and `dt = 0` steps were refused with the weights bit-identical, each controller's
//! state was saved and loaded back through a static buffer, an offline fit ran. See
//! `tests/firmware/src/main.rs` for the exit-code bits.
//!
//! Only on x86_64 Linux (the binary's entry point and syscalls are written for it; no
//! embedded target is installed on these machines). Elsewhere the test prints why it is
//! skipped and passes.

#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
#[test]
fn firmware_links_without_allocator_and_runs() {
    eprintln!("skipped: the firmware link check needs an x86_64 Linux host (its _start and syscalls are x86_64 Linux)");
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
fn firmware_links_without_allocator_and_runs() {
    use std::path::{Path, PathBuf};
    use std::process::Command;

    const BIN: &str = "omr-firmware-check";

    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf();
    let firmware = root.join("tests").join("firmware");
    let target_dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|d| if d.is_absolute() { d } else { root.join(d) })
        .unwrap_or_else(|| root.join("target"))
        .join("firmware");

    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(&firmware)
        .arg("rustc")
        .arg("--release")
        .arg("--manifest-path")
        .arg(firmware.join("Cargo.toml"))
        .args(["--bin", BIN])
        .arg("--target-dir")
        .arg(&target_dir)
        .args(["--", "-C", "link-arg=-nostartfiles", "-C", "link-arg=-static"]);
    // Flags meant for the outer build (coverage instrumentation, target-cpu, a cross
    // target) would change what this link proves, or break it; the firmware build is its own.
    for var in
        ["RUSTFLAGS", "CARGO_ENCODED_RUSTFLAGS", "CARGO_BUILD_RUSTFLAGS", "CARGO_BUILD_TARGET", "CARGO_TARGET_DIR"]
    {
        cmd.env_remove(var);
    }
    let build = cmd.output().expect("run cargo rustc for the firmware check");
    let stderr = String::from_utf8_lossy(&build.stderr);
    assert!(
        build.status.success(),
        "the firmware-shaped binary did not build or link ({}).\n\
         \"no global memory allocator found\" below means something in omr-core needs `alloc`.\n{stderr}",
        build.status
    );

    let exe = target_dir.join("release").join(BIN);
    assert!(exe.is_file(), "cargo succeeded but {} is missing", exe.display());

    // No allocator may have been linked in. Prefer `nm`'s symbol table; without `nm`, scan
    // the file for the names (the release profile keeps the symbol table, only debug info
    // is stripped).
    let symbols: Vec<String> = match Command::new("nm").arg(&exe).output() {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter_map(|l| l.split_whitespace().last().map(str::to_owned))
            .collect(),
        _ => {
            eprintln!("nm not available: scanning the binary's bytes for symbol names");
            let bytes = std::fs::read(&exe).expect("read the firmware binary");
            let names = [
                "_start",
                "__rust_alloc",
                "__rust_alloc_zeroed",
                "__rust_realloc",
                "__rust_dealloc",
                "__rust_alloc_error_handler",
                "__rg_alloc",
                "_ZN5alloc",
                "malloc",
                "calloc",
                "realloc",
                "posix_memalign",
                "aligned_alloc",
            ];
            names.iter().filter(|n| bytes.windows(n.len()).any(|w| w == n.as_bytes())).map(|n| n.to_string()).collect()
        }
    };
    assert!(
        symbols.iter().any(|s| s == "_start"),
        "no `_start` among the symbols: the symbol table is missing, so the allocator check below would prove nothing"
    );
    let allocator: Vec<&String> = symbols
        .iter()
        .filter(|s| {
            s.contains("__rust_alloc")
                || s.contains("__rust_realloc")
                || s.contains("__rust_dealloc")
                || s.contains("__rg_")
                || s.starts_with("_ZN5alloc")
                || ["malloc", "calloc", "realloc", "free", "posix_memalign", "aligned_alloc"].contains(&s.as_str())
        })
        .collect();
    assert!(allocator.is_empty(), "allocator symbols in the firmware binary: {allocator:?}");

    let run = Command::new(&exe).output().expect("run the firmware binary");
    let stdout = String::from_utf8_lossy(&run.stdout);
    println!("{stdout}");
    assert_eq!(
        run.status.code(),
        Some(0),
        "firmware checks failed (exit code bits are listed in tests/firmware/src/main.rs):\n{stdout}"
    );
    for part in ["f32, K = 25", "f64, K = 100", "fit K = 16", "persist f32, K = 25", "persist f64, K = 100"] {
        assert!(stdout.contains(part), "no `{part}` in the output:\n{stdout}");
    }
}
