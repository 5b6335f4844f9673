//! The C closed-loop program (`tests/c/closed_loop.c`) against the same loop through
//! omr-core (`mirror.rs`): every output, allocation, status and saved byte bit for bit.
//!
//! Built twice with the system `cc`: hosted (`hosted_main.c`, stdio) and freestanding
//! (`freestanding_start.c`: `-ffreestanding -nostdlib -static`, its own `_start`, and only
//! `memcpy`, `memmove` and `memset` defined beside the staticlib), which shows that
//! `libomr_ffi.a` needs nothing else from a C library.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::{Lib, STRICT, crate_dir, run, scratch, staticlib};

/// Flags of every C compile: C99, warnings as errors, no floating-point contraction (the
/// plant's arithmetic must be the Rust mirror's, operation for operation).
fn c_flags() -> Vec<&'static str> {
    let mut f = vec!["-std=c99", "-O2", "-ffp-contract=off"];
    f.extend(STRICT);
    f
}

fn sources() -> (PathBuf, PathBuf) {
    let c = crate_dir().join("tests").join("c");
    (c.clone(), crate_dir().join("include"))
}

/// Compares the program's text with the mirror's line by line, naming the first line that
/// differs.
fn assert_same_text(program: &str, c_text: &str) {
    let rust_text = crate::mirror::closed_loop_text();
    if c_text == rust_text {
        return;
    }
    let (c_lines, r_lines): (Vec<&str>, Vec<&str>) = (c_text.lines().collect(), rust_text.lines().collect());
    let at = c_lines.iter().zip(&r_lines).position(|(a, b)| a != b).unwrap_or(c_lines.len().min(r_lines.len()));
    // The last instantiation header before the difference, for context.
    let section = c_lines[..at.min(c_lines.len())].iter().rev().find(|l| l.starts_with("instantiation"));
    panic!(
        "{program}: its output differs from omr-core's at line {} of {} / {} ({}):\n  C:    {}\n  Rust: {}",
        at + 1,
        c_lines.len(),
        r_lines.len(),
        section.unwrap_or(&"?"),
        c_lines.get(at).unwrap_or(&"<end>"),
        r_lines.get(at).unwrap_or(&"<end>"),
    );
}

fn run_program(exe: &Path) -> String {
    run_program_with_stderr(exe).0
}

/// As [`run_program`], also returning what the program wrote to stderr.
fn run_program_with_stderr(exe: &Path) -> (String, String) {
    let out = Command::new(exe).output().unwrap_or_else(|e| panic!("run {}: {e}", exe.display()));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{} failed its own checks (exit code bits in tests/c/closed_loop.h); its output ends:\n{}",
        exe.display(),
        text.lines().rev().take(5).collect::<Vec<_>>().join("\n")
    );
    (text, String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn c_closed_loop_matches_omr_core_bit_for_bit() {
    let lib = staticlib(Lib::Release);
    let (c, include) = sources();
    let exe = scratch("c_program").join("closed_loop");
    run(
        Command::new("cc")
            .args(c_flags())
            .arg("-I")
            .arg(&include)
            .arg(c.join("closed_loop.c"))
            .arg(c.join("hosted_main.c"))
            .arg(lib)
            .arg("-o")
            .arg(&exe),
        "compile and link the hosted C program",
    );
    let text = run_program(&exe);
    assert!(text.contains("instantiation f64k25"), "no f64k25 section in the output");
    assert_same_text("closed_loop (hosted)", &text);
}

/// `cc` for the freestanding program against `lib`: no C library, no start files.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
fn freestanding_cc(lib: &Path, exe: &Path) -> Command {
    let (c, include) = sources();
    let mut cmd = Command::new("cc");
    cmd.args(c_flags())
        .args(["-ffreestanding", "-fno-builtin", "-fno-tree-loop-distribute-patterns", "-fno-stack-protector"])
        .args(["-nostdlib", "-static", "-fno-pie", "-no-pie"])
        .arg("-I")
        .arg(&include)
        .arg(c.join("closed_loop.c"))
        .arg(c.join("freestanding_start.c"))
        .arg(lib)
        .arg("-o")
        .arg(exe);
    cmd
}

#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
fn c_closed_loop_freestanding_needs_only_memcpy_memmove_memset() {
    let lib = staticlib(Lib::Release);
    let exe = scratch("c_freestanding").join("closed_loop");
    run(
        &mut freestanding_cc(lib, &exe),
        "compile and link the freestanding C program (an undefined reference names what the staticlib needs)",
    );
    let (text, stderr) = run_program_with_stderr(&exe);
    assert_same_text("closed_loop (freestanding)", &text);

    // The stack high-water of each function (freestanding_start.c paints 256 KiB below the
    // measuring frame): printed for the README, and each must have stayed inside the paint
    // (else it is only a lower bound) and above the bare call's return address.
    const DEPTH: usize = 256 << 10;
    let stack: Vec<(&str, usize)> = stderr
        .lines()
        .filter_map(|l| l.strip_prefix("stack "))
        .filter_map(|l| l.rsplit_once(' '))
        .map(|(what, n)| (what, n.parse().expect("a byte count")))
        .collect();
    println!("stack high-water (bytes), x86_64 -O ffi profile:\n{stderr}");
    assert_eq!(stack.len(), 3 * 4, "expected init, step, save, load per instantiation:\n{stderr}");
    for (what, n) in stack {
        assert!(n > 8 && n < DEPTH + 256, "{what}: {n} bytes is outside what the paint can measure");
    }

    // What the crate's own object (fat LTO: omr-ffi, omr-core, their dependencies and
    // `core`, in one member) leaves undefined, where `nm` is available: only the three. The
    // archive's other members are compiler-rt's objects, which a linker pulls only for a
    // symbol that is still undefined (here none: the link above needed nothing else).
    if let Ok(out) = Command::new("nm").args(["--format=posix", "--undefined-only"]).arg(lib).output()
        && out.status.success()
    {
        let listing = String::from_utf8_lossy(&out.stdout);
        let mut member = String::new();
        let mut needed = std::collections::BTreeSet::new();
        let mut members = 0;
        for line in listing.lines() {
            if let Some(name) = line.strip_suffix("]:").and_then(|l| l.rsplit_once('[')).map(|(_, m)| m) {
                member = name.to_owned();
                members += usize::from(member.starts_with("omr_ffi-"));
                continue;
            }
            let mut w = line.split_whitespace();
            if let (true, Some(name), Some("U")) = (member.starts_with("omr_ffi-"), w.next(), w.next()) {
                needed.insert(name.to_owned());
            }
        }
        assert_eq!(members, 1, "expected one omr_ffi object in the fat-LTO archive:\n{listing}");
        let unexpected: Vec<&String> =
            needed.iter().filter(|s| !["memcpy", "memmove", "memset"].contains(&s.as_str())).collect();
        assert!(unexpected.is_empty(), "libomr_ffi.a needs symbols beyond memcpy/memmove/memset: {unexpected:?}");
    }
}

/// What the panic handler calls in a `link-check` staticlib; defined nowhere.
pub(crate) const PANIC_SYMBOL: &str = "omr_link_check_no_panic_path";

/// Links the freestanding program against `lib`; on failure, links it again with
/// `tests/c/panic_stub.c` (which defines [`PANIC_SYMBOL`]) and lists the panic sites of
/// that program. Returns the executable, or the linker's output and the sites.
fn link_check(lib: &Path, name: &str) -> Result<PathBuf, (String, Vec<String>)> {
    let exe = scratch(name).join("closed_loop");
    let out = freestanding_cc(lib, &exe).output().expect("run cc");
    if out.status.success() {
        return Ok(exe);
    }
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let diag = scratch(name).join("closed_loop_diagnose");
    let mut cmd = freestanding_cc(lib, &diag);
    cmd.arg(crate_dir().join("tests").join("c").join("panic_stub.c"));
    let sites = match cmd.output() {
        Ok(o) if o.status.success() => omr_testkit::panic_sites::panic_sites(&diag, PANIC_SYMBOL),
        Ok(o) => vec![format!("(the diagnosis link failed too:)\n{}", String::from_utf8_lossy(&o.stderr))],
        Err(e) => vec![format!("(could not run cc for the diagnosis: {e})")],
    };
    Err((stderr, sites))
}

/// Issue 14 item 4's link-time proof on the C side: the freestanding program linked against
/// the staticlib built with the `link-check` feature, whose panic handler calls
/// `omr_link_check_no_panic_path`, a symbol nothing defines. The program is linked without
/// `--gc-sections`, so the whole fat-LTO object is kept: every exported function of the C
/// ABI, called by the program or not. It links only if LTO proved every panic path in them
/// dead; otherwise the test lists each call into the panic machinery (function, inlined
/// frames, source lines).
///
/// Runs in the suite since omr-core's entry points are panic-free (issue 14 item 4).
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
fn link_check_no_panic_path_survives() {
    match link_check(staticlib(Lib::LinkCheck), "c_link_check") {
        Ok(exe) => {
            let text = run_program(&exe);
            assert_same_text("closed_loop (link-check)", &text);
        }
        Err((stderr, sites)) => panic!(
            "the link-check staticlib does not link: {} call site(s) into the panic machinery survived fat LTO:\n{}\n\n\
             linker output:\n{stderr}",
            sites.len(),
            sites.join("\n")
        ),
    }
}

/// The proof can fail: with the `deliberate-panic` feature (one exported function indexing
/// a table with an index from C) the link fails on the undefined panic symbol, and the
/// diagnosis names that function.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
fn link_check_catches_a_deliberate_panic_and_names_it() {
    let Err((stderr, sites)) = link_check(staticlib(Lib::Deliberate), "c_link_check_deliberate") else {
        panic!("the staticlib with a deliberate panic path linked: the link check proves nothing");
    };
    assert!(
        stderr.contains(&format!("undefined reference to `{PANIC_SYMBOL}'")),
        "the link failed, but not on the panic symbol:\n{stderr}"
    );
    let deliberate: Vec<&String> = sites.iter().filter(|s| s.starts_with("omr_link_check_deliberate_panic ")).collect();
    assert!(
        !deliberate.is_empty(),
        "the diagnosis does not name `omr_link_check_deliberate_panic`:\n{}",
        sites.join("\n")
    );
    // And `link_check_finds_no_panic_site_in_omr_ffi_itself` would place it in omr-ffi.
    assert!(deliberate.iter().all(|s| in_omr_ffi(s)), "the deliberate site is not placed in omr-ffi: {deliberate:?}");
}

/// Whether a panic site (a line of `panic_sites`) is omr-ffi's own: its innermost frame in
/// this workspace is in `crates/omr-ffi/`, or it has none.
pub(crate) fn in_omr_ffi(site: &str) -> bool {
    let (_, frames) = site.split_once(": ").unwrap_or(("", site));
    // addr2line -f -i: function, file:line, function, file:line, ... innermost first.
    let innermost = frames.split(" | ").skip(1).step_by(2).find(|f| f.contains("/crates/"));
    innermost.is_none_or(|f| f.contains("/crates/omr-ffi/"))
}

/// The part of the proof that is omr-ffi's own, kept apart so that a panic path that comes
/// back into omr-core later is told from one in the C ABI: no surviving panic site comes
/// from omr-ffi's code. A site belongs to the crate whose source holds its innermost frame
/// in this workspace (`crates/<crate>/src`, from the line tables): a bounds check in
/// omr-core inlined into an `omr_f32k25_*` function is omr-core's.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
fn link_check_finds_no_panic_site_in_omr_ffi_itself() {
    let Err((_, sites)) = link_check(staticlib(Lib::LinkCheck), "c_link_check_own") else {
        return; // No panic path at all.
    };
    let own: Vec<&String> = sites.iter().filter(|s| in_omr_ffi(s)).collect();
    assert!(!sites.is_empty() && !sites[0].starts_with('('), "the diagnosis failed: {sites:?}");
    assert!(
        own.is_empty(),
        "panic sites in omr-ffi's own code (or with no workspace frame to place them):\n{}",
        own.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n")
    );
}
