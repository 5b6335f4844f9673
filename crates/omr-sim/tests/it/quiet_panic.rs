//! A corrupted snapshot that made rapier panic in `Plant::from_snapshot`'s trial step was refused, but the caught panic still printed its message and (with RUST_BACKTRACE) a full backtrace to stderr (issue 13, item 12). Caught panics are silent now; a panic elsewhere still reaches the hook that was installed before.

use std::process::Command;

use omr_core::nalgebra::Vector3;
use omr_sim::{Plant, PlantOptions, Robot, SimError};

const CHILD: &str = "OMR_SIM_QUIET_PANIC_CHILD";

/// Runs `test` of this binary in a child process, RUST_BACKTRACE=full, output not captured
/// by libtest; returns (success, stdout, stderr).
fn child(test: &str) -> (bool, String, String) {
    let o = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", test, "--nocapture", "--test-threads", "1"])
        .env(CHILD, "1")
        .env("RUST_BACKTRACE", "full")
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Corrupted snapshots until `want` of them are refused because the trial step panicked.
fn restore_corrupted(want: usize) -> usize {
    let mut p = Plant::new(Robot::walker(), PlantOptions::default()).unwrap();
    let tau = Vector3::new(50.0, 10.0, 1.0);
    for _ in 0..50 {
        p.step_wrench(&tau).unwrap();
    }
    let good = p.snapshot();
    let mut caught = 0;
    for i in 4..good.len() {
        for delta in [0x01u8, 0x80, 0x5b] {
            let mut v = good.clone();
            v[i] = v[i].wrapping_add(delta);
            if let Err(SimError::Snapshot { reason: m, .. }) = Plant::from_snapshot(&v) {
                if m.contains("trial step") {
                    caught += 1;
                    if caught == want {
                        return caught;
                    }
                }
            }
        }
    }
    caught
}

#[test]
fn child_restore() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    let n = restore_corrupted(5);
    println!("CAUGHT {n}");
}

#[test]
fn child_hook_chain() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    std::panic::set_hook(Box::new(|_| eprintln!("OWN HOOK")));
    // The first catch wraps the hook installed above...
    let n = restore_corrupted(3);
    println!("CAUGHT {n}");
    // ...which still sees a panic outside the plant's catch.
    let r = std::panic::catch_unwind(|| panic!("elsewhere"));
    assert!(r.is_err());
}

#[test]
fn child_threads() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    std::panic::set_hook(Box::new(|_| eprintln!("OWN HOOK")));
    // Guarded restores on one thread while another panics on its own, 50 times: the
    // silent hook is installed and removed many times meanwhile.
    let restorer = std::thread::spawn(|| (0..4).map(|_| restore_corrupted(5)).sum::<usize>());
    let mut own = 0;
    while !restorer.is_finished() || own < 50 {
        if own < 50 {
            assert!(std::panic::catch_unwind(|| panic!("elsewhere {own}")).is_err());
            own += 1;
        }
        std::thread::yield_now();
    }
    println!("CAUGHT {}", restorer.join().unwrap());
    // The program's hook is back once no guarded call runs.
    assert!(std::panic::catch_unwind(|| panic!("after")).is_err());
}

#[test]
fn a_caught_rapier_panic_prints_nothing() {
    let (ok, out, err) = child("quiet_panic::child_restore");
    assert!(ok, "{out}\n{err}");
    assert!(out.contains("CAUGHT 5"), "the child found corruptions refused by the trial step: {out}");
    assert!(!err.contains("panicked"), "a caught panic reached stderr:\n{err}");
    assert!(!err.contains("stack backtrace"), "{err}");
    assert_eq!(err.trim(), "", "stderr is empty");
}

#[test]
fn other_panics_still_reach_the_previous_hook() {
    let (ok, out, err) = child("quiet_panic::child_hook_chain");
    assert!(ok, "{out}\n{err}");
    assert!(out.contains("CAUGHT 3"), "{out}");
    assert_eq!(err.matches("OWN HOOK").count(), 1, "exactly the one panic outside the plant:\n{err}");
}

#[test]
fn a_panic_of_another_thread_during_a_guarded_call_still_reaches_the_hook() {
    let (ok, out, err) = child("quiet_panic::child_threads");
    assert!(ok, "{out}\n{err}");
    assert!(out.contains("CAUGHT 20"), "{out}");
    assert_eq!(
        err.matches("OWN HOOK").count(),
        51,
        "each of the 51 panics outside the plant, none of the caught ones:\n{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}
