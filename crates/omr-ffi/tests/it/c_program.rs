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
    let out = Command::new(exe).output().unwrap_or_else(|e| panic!("run {}: {e}", exe.display()));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{} failed its own checks (exit code bits in tests/c/closed_loop.h); its output ends:\n{}",
        exe.display(),
        text.lines().rev().take(5).collect::<Vec<_>>().join("\n")
    );
    text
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
    let text = run_program(&exe);
    assert_same_text("closed_loop (freestanding)", &text);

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

/// Issue 14 item 4's link-time proof on the C side: the freestanding program linked against
/// the staticlib built with the `link-check` feature, whose panic handler calls
/// `omr_link_check_no_panic_path`, a symbol nothing defines. It links only if fat LTO
/// proved every panic path in the C ABI's functions dead; otherwise the linker names each
/// function that still reaches the handler.
///
/// Ignored until omr-core's entry points are panic-free (helper "nopanic", issue 14 item
/// 4): switch it on by deleting the `#[ignore]` line. Run it by hand with
/// `cargo test -p omr-ffi --test it -- --ignored link_check`.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[test]
#[ignore = "needs issue 14 item 4 (panic-free omr-core) to land; see the doc comment"]
fn link_check_no_panic_path_survives() {
    let lib = staticlib(Lib::LinkCheck);
    let exe = scratch("c_link_check").join("closed_loop");
    let out = freestanding_cc(lib, &exe).output().expect("run cc");
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let sites: Vec<&str> = stderr.lines().filter(|l| l.contains("in function")).collect();
        panic!(
            "the link-check staticlib does not link: {} panic path(s) survived fat LTO:\n{}\n\nfull linker output:\n{stderr}",
            sites.len(),
            sites.join("\n")
        );
    }
    let text = run_program(&exe);
    assert_same_text("closed_loop (link-check)", &text);
}
