//! Naming the panic paths that survived a link: the call sites into the panic machinery of
//! a program linked with a definition of the panic handler's symbol, from its disassembly
//! (`objdump`) and line tables (`addr2line`). Used by the workspace's firmware check
//! (`tests/tests/it/firmware.rs`) and by omr-ffi's C link check.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// The panic handler's machinery: what a panic site calls, not a panic site itself.
fn machinery(name: &str, stub: &str) -> bool {
    name.starts_with("core::") || name.contains("rust_begin_unwind") || name == stub
}

/// Every call from outside the panic machinery into a machinery function from which the
/// panic handler or `stub` (the symbol it calls, defined in this program) can be reached: the function that
/// holds it, the callee and the inlined frames at that address (function and source line,
/// innermost first). Empty if neither is there. Without `objdump`, one line saying so.
pub fn panic_sites(exe: &Path, stub: &str) -> Vec<String> {
    let Ok(dis) = Command::new("objdump").args(["-d", "--no-show-raw-insn", "-C"]).arg(exe).output() else {
        return vec!["(objdump not found: cannot list the panic sites)".into()];
    };
    let dis = String::from_utf8_lossy(&dis.stdout);
    // Functions by start address; call and jump edges (site address, caller, callee).
    let mut names: BTreeMap<u64, String> = BTreeMap::new();
    let mut edges: Vec<(u64, u64, u64)> = Vec::new();
    let mut current = None;
    for line in dis.lines() {
        if let Some((addr, rest)) = line.split_once(" <")
            && let (Ok(a), Some(name)) = (u64::from_str_radix(addr.trim(), 16), rest.strip_suffix(">:"))
        {
            names.insert(a, name.to_owned());
            current = Some(a);
            continue;
        }
        // "  4011a0:\tcall   401000 <core::panicking::panic_bounds_check>"
        let Some(func) = current else { continue };
        let Some((site, insn)) = line.trim_start().split_once(":\t") else { continue };
        let mut parts = insn.split_whitespace();
        let (Some(op), Some(target)) = (parts.next(), parts.next()) else { continue };
        if !(op.starts_with("call") || op.starts_with('j')) {
            continue;
        }
        if let (Ok(site), Ok(target)) = (u64::from_str_radix(site, 16), u64::from_str_radix(target, 16)) {
            edges.push((site, func, target));
        }
    }
    // Jumps inside a function target addresses that start no function: keep only calls and
    // tail calls into function starts.
    edges.retain(|(_, caller, callee)| names.contains_key(callee) && caller != callee);
    // The walk starts at the panic handler as well as at `stub`: the staticlib is
    // position-independent code, so the handler calls `stub` through the GOT, an edge the
    // disassembly does not show.
    let mut reach: BTreeSet<u64> =
        names.iter().filter(|(_, n)| n.as_str() == stub || n.contains("rust_begin_unwind")).map(|(&a, _)| a).collect();
    if reach.is_empty() {
        return Vec::new();
    }
    loop {
        let before = reach.len();
        for &(_, caller, callee) in &edges {
            if reach.contains(&callee) {
                reach.insert(caller);
            }
        }
        if reach.len() == before {
            break;
        }
    }
    let mut sites = Vec::new();
    for &(site, caller, callee) in &edges {
        let (cname, tname) = (&names[&caller], &names[&callee]);
        if !reach.contains(&callee) || !machinery(tname, stub) || machinery(cname, stub) {
            continue;
        }
        let frames = Command::new("addr2line")
            .args(["-f", "-i", "-C", "-e"])
            .arg(exe)
            .arg(format!("{site:x}"))
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).lines().collect::<Vec<_>>().join(" | "))
            .unwrap_or_else(|_| "(addr2line not found)".into());
        sites.push(format!("{cname} at {site:#x} calls {tname}: {frames}"));
    }
    sites
}
