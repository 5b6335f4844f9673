//! Firmware-shaped link proof: omr-core's public entry points in a `#![no_std]`,
//! `#![no_main]` binary with no global allocator, `panic = "abort"`, no C start files, no
//! C library, and a panic handler that calls a symbol defined nowhere.
//!
//! The binaries are `tests/firmware`'s (its own Cargo workspace; its `build.rs` links every
//! binary with `-nostartfiles -static`). These tests build them with
//!
//! ```text
//! cargo build --release --manifest-path tests/firmware/Cargo.toml --target-dir target/firmware \
//!     --bin omr-firmware-check-f32 --bin omr-firmware-check-f64 --bin omr-instr-counts [--features ...]
//! ```
//!
//! (a separate target directory, so the inner cargo never waits on the outer one's lock).
//! The check is one binary per scalar type so that the two fat-LTO builds, each
//! single-threaded, run side by side; `omr-instr-counts` is built in the same invocation
//! so that `scripts/instr-counts.sh`, run after the tests, finds it built.
//!
//! - [`firmware_links_without_allocator_or_panic_and_runs`]: the plain builds link, which
//!   proves that nothing in omr-core needs `alloc` ("no global memory allocator found"
//!   otherwise) and that the optimizer removed every panic path from every entry point the
//!   binary calls ("undefined symbol: omr_panic_path_survives_in_link" otherwise: the test
//!   then rebuilds with the `diagnose-panics` feature and names the functions and source
//!   lines that still call into the panic machinery). No allocator symbol made it in, and
//!   running each exits with 0 (see `tests/firmware/src/check.rs` for the exit-code bits);
//!   they print the stack high-water marks of each instantiation's entry points.
//! - [`firmware_panic_proof_catches_a_panic_site`]: a small binary of the same workspace
//!   and runtime, `omr-panic-teeth` (one controller step beside one deliberate
//!   out-of-bounds indexing), must fail to link with that symbol, and the diagnosis must
//!   name the function that holds it, and nothing else. (Its own binary, not a feature of
//!   the check: each fat-LTO build of the check takes minutes, the small one seconds.)
//!
//! Only on x86_64 Linux (the binary's entry point and syscalls are written for it; no
//! embedded target is installed on these machines). Elsewhere the tests
//! are reported as ignored (`#[ignore]`), so a run there never counts them as passed.

/// Off x86_64 Linux the test is reported as ignored (its `_start` and syscalls are x86_64
/// Linux's), never as passed.
#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
#[test]
#[ignore = "the firmware link check needs an x86_64 Linux host"]
fn firmware_links_without_allocator_or_panic_and_runs() {}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
fn firmware_links_without_allocator_or_panic_and_runs() {
    let _serial = linux::SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let build = linux::build(&linux::BUILT_WITH_CHECKS, &[]);
    let stderr = String::from_utf8_lossy(&build.status.stderr).into_owned();
    if !build.status.status.success() && stderr.contains(linux::PANIC_SYMBOL) {
        // Name the panic sites: the same binaries with the symbol defined link.
        let diag = linux::build(&linux::CHECKS, &["diagnose-panics"]);
        let sites = if diag.status.status.success() {
            linux::CHECKS.iter().flat_map(|bin| linux::panic_sites(&diag.exe(bin))).collect::<Vec<_>>().join("\n")
        } else {
            format!("(the diagnose-panics build failed too:)\n{}", String::from_utf8_lossy(&diag.status.stderr))
        };
        panic!(
            "a panic path survives in the firmware binary: the link failed on `{}`.\n\
             Call sites into the panic machinery (function, then the inlined frames and source lines):\n{sites}",
            linux::PANIC_SYMBOL
        );
    }
    assert!(
        build.status.status.success(),
        "the firmware-shaped binaries did not build or link ({}).\n\
         \"no global memory allocator found\" below means something in omr-core needs `alloc`.\n{stderr}",
        build.status.status
    );
    let mut stdout = String::new();
    for bin in linux::CHECKS {
        let exe = build.exe(bin);
        assert!(exe.is_file(), "cargo succeeded but {} is missing", exe.display());
        stdout += &checked_run(&exe);
    }
    println!("{stdout}");
    let instantiations = ["f32, K = 25", "f64, K = 25", "f32, K = 100", "f64, K = 100", "f32, K = 400", "f64, K = 400"];
    for name in instantiations {
        for config in ["paper", "pd", "dormancy", "improved"] {
            let part = format!("{name}, {config}: ");
            assert!(stdout.contains(&part), "no `{part}` in the output:\n{stdout}");
        }
        // The stack line, with a plausible figure for each entry point: more than a frame
        // (the pattern was overwritten) and less than the painted stack.
        let line = stdout
            .lines()
            .find(|l| l.starts_with(&format!("omr-firmware-check: stack {name}: ")))
            .unwrap_or_else(|| panic!("no stack line for {name}:\n{stdout}"));
        for entry in ["new", "init_in", "step", "step_with_wheels", "save", "load"] {
            let bytes = linux::figure(line, entry).unwrap_or_else(|| panic!("no `{entry} N B` in `{line}`"));
            assert!((16..1 << 20).contains(&bytes), "implausible stack figure for {entry} in `{line}`");
        }
    }
    for part in ["wheels f32: layouts and maps ok", "wheels f64: layouts and maps ok"] {
        assert!(stdout.contains(part), "no `{part}` in the output:\n{stdout}");
    }
    for k in [25, 100, 400] {
        for scalar in ["f32", "f64"] {
            let part = format!("fit {scalar} K = {k} (k-means++)");
            assert!(stdout.contains(&part), "no `{part}` in the output:\n{stdout}");
        }
    }
}

/// Checks that no allocator symbol is in `exe`, runs it, requires exit code 0 and returns
/// its output.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn checked_run(exe: &std::path::Path) -> String {
    use std::process::Command;

    // No allocator may have been linked in. Prefer `nm`'s symbol table; without `nm`, scan
    // the file for the names (the release profile keeps the symbol table).
    let symbols: Vec<String> = match Command::new("nm").arg(exe).output() {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter_map(|l| l.split_whitespace().last().map(str::to_owned))
            .collect(),
        _ => {
            eprintln!("nm not available: scanning the binary's bytes for symbol names");
            let bytes = std::fs::read(exe).expect("read the firmware binary");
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

    let run = Command::new(exe).output().expect("run the firmware binary");
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert_eq!(
        run.status.code(),
        Some(0),
        "firmware checks of {} failed (exit code bits are listed in tests/firmware/src/check.rs):\n{stdout}",
        exe.display()
    );
    stdout
}

/// Off x86_64 Linux the test is reported as ignored (its `_start` and syscalls are x86_64
/// Linux's), never as passed.
#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
#[test]
#[ignore = "the firmware link check needs an x86_64 Linux host"]
fn firmware_panic_proof_catches_a_panic_site() {}

/// The proof has teeth: one indexing the optimizer cannot prove in bounds fails the link,
/// and the diagnosis names the function that holds it.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
fn firmware_panic_proof_catches_a_panic_site() {
    let _serial = linux::SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let build = linux::build(&[linux::TEETH], &[]);
    let stderr = String::from_utf8_lossy(&build.status.stderr);
    assert!(!build.status.status.success(), "a binary with a deliberate panic site linked: the proof proves nothing");
    assert!(
        stderr.contains(linux::PANIC_SYMBOL),
        "the deliberate panic site failed the build, but not on `{}`:\n{stderr}",
        linux::PANIC_SYMBOL
    );
    let diag = linux::build(&[linux::TEETH], &["diagnose-panics"]);
    assert!(
        diag.status.status.success(),
        "the diagnose-panics build did not link:\n{}",
        String::from_utf8_lossy(&diag.status.stderr)
    );
    let sites = linux::panic_sites(&diag.exe(linux::TEETH));
    assert!(
        sites.iter().any(|s| s.contains("deliberate_panic_site")),
        "the diagnosis does not name `deliberate_panic_site`:\n{}",
        sites.join("\n")
    );
    // The site is the only one: omr-core contributes none.
    assert!(
        sites.iter().all(|s| s.contains("deliberate_panic_site")),
        "panic sites besides the deliberate one:\n{}",
        sites.join("\n")
    );
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
mod linux {
    use std::path::{Path, PathBuf};
    use std::process::{Command, Output};
    use std::sync::Mutex;

    /// The builds share one target directory: one at a time.
    pub static SERIAL: Mutex<()> = Mutex::new(());

    /// What the panic handler calls in a plain build (defined nowhere).
    pub const PANIC_SYMBOL: &str = "omr_panic_path_survives_in_link";

    /// What the panic handler calls in a `diagnose-panics` build (defined there).
    const STUB: &str = "omr_panic_stub";

    /// The link proof of every entry point, one binary per scalar type.
    pub const CHECKS: [&str; 2] = ["omr-firmware-check-f32", "omr-firmware-check-f64"];

    /// What the plain build makes: the checks, and the instruction counts' binary (built
    /// beside them for `scripts/instr-counts.sh`).
    pub const BUILT_WITH_CHECKS: [&str; 3] = [CHECKS[0], CHECKS[1], "omr-instr-counts"];

    /// The proof's teeth: one deliberate panic site beside one controller step.
    pub const TEETH: &str = "omr-panic-teeth";

    pub struct Build {
        pub status: Output,
        /// Where cargo put the binaries.
        dir: PathBuf,
    }

    impl Build {
        /// The path of binary `bin`.
        pub fn exe(&self, bin: &str) -> PathBuf {
            self.dir.join(bin)
        }
    }

    /// Builds the firmware workspace's binaries `bins` with `features`, in one cargo
    /// invocation (so that their fat-LTO steps run in parallel).
    pub fn build(bins: &[&str], features: &[&str]) -> Build {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf();
        let firmware = root.join("tests").join("firmware");
        let target_dir = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .map(|d| if d.is_absolute() { d } else { root.join(d) })
            .unwrap_or_else(|| root.join("target"))
            .join("firmware");
        let mut cmd = Command::new(env!("CARGO"));
        cmd.current_dir(&firmware)
            .arg("build")
            .arg("--release")
            .arg("--manifest-path")
            .arg(firmware.join("Cargo.toml"))
            .arg("--target-dir")
            .arg(&target_dir);
        for bin in bins {
            cmd.args(["--bin", bin]);
        }
        if !features.is_empty() {
            cmd.arg("--features").arg(features.join(","));
        }
        // Flags meant for the outer build (coverage instrumentation, target-cpu, a cross
        // target) would change what this link proves, or break it; the firmware build is its own.
        for var in
            ["RUSTFLAGS", "CARGO_ENCODED_RUSTFLAGS", "CARGO_BUILD_RUSTFLAGS", "CARGO_BUILD_TARGET", "CARGO_TARGET_DIR"]
        {
            cmd.env_remove(var);
        }
        let status = cmd.output().expect("run cargo rustc for the firmware check");
        Build { status, dir: target_dir.join("release") }
    }

    /// `N` in `... <entry> N B ...` of a stack line.
    pub fn figure(line: &str, entry: &str) -> Option<usize> {
        let words: Vec<&str> = line.split([' ', ',', ':']).filter(|w| !w.is_empty()).collect();
        words.windows(3).find(|w| w[0] == entry && w[2] == "B").and_then(|w| w[1].parse().ok())
    }

    /// The surviving panic sites of a `diagnose-panics` binary (omr-testkit's walk from the
    /// panic stub through the disassembly and line tables).
    pub fn panic_sites(exe: &Path) -> Vec<String> {
        omr_testkit::panic_sites::panic_sites(exe, STUB)
    }
}
