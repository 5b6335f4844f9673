//! Outputs were written to a temporary file renamed over the path, so a FIFO, a symbolic link or a device at the path became a regular file (issue 13, item 2). The rule of `omr_sim::output` now: a new name is created, a regular file replaced atomically, a link written through (and kept), anything else refused naming the argument, without opening it.

#![cfg(unix)]

use crate::common;

use std::os::unix::fs::{FileTypeExt, PermissionsExt, symlink};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use omr_sim::output::{self, AtomicFile, OutputError};
use omr_sim::{LogOptions, McapLogger, RunOptions, Scenario, run_observed};

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_new_name_is_created_and_a_regular_file_replaced_atomically() {
    let dir = common::scratch("out-regular");
    let new = dir.join("new.txt");
    assert_eq!(output::write(&new, "x", b"one").unwrap(), new);
    assert_eq!(std::fs::read(&new).unwrap(), b"one");
    // Replaced: until the commit the old contents stay whole, with its mode kept after.
    std::fs::set_permissions(&new, std::fs::Permissions::from_mode(0o640)).unwrap();
    let mut f = AtomicFile::create(&new, "x").unwrap();
    std::io::Write::write_all(f.file(), b"two, longer").unwrap();
    assert_eq!(std::fs::read(&new).unwrap(), b"one", "untouched before the commit");
    assert!(f.temp_path().starts_with(&dir), "the temporary file is beside the target");
    f.commit().unwrap();
    assert_eq!(std::fs::read(&new).unwrap(), b"two, longer");
    assert_eq!(std::fs::metadata(&new).unwrap().permissions().mode() & 0o777, 0o640);
    // Dropped without a commit: the target as it was, the temporary file gone.
    let mut f = AtomicFile::create(&new, "x").unwrap();
    std::io::Write::write_all(f.file(), b"three").unwrap();
    drop(f);
    assert_eq!(std::fs::read(&new).unwrap(), b"two, longer");
    assert_eq!(entries(&dir), ["new.txt"]);
}

#[test]
fn a_symlink_is_written_through_and_stays_a_link() {
    let dir = common::scratch("out-link");
    let target = dir.join("target.txt");
    std::fs::write(&target, b"old").unwrap();
    let link = dir.join("link.txt");
    symlink("target.txt", &link).unwrap(); // relative, resolved from the link's directory
    let chain = dir.join("chain.txt");
    symlink(&link, &chain).unwrap();
    assert_eq!(output::write(&chain, "x", b"new").unwrap(), target);
    assert_eq!(std::fs::read(&target).unwrap(), b"new");
    for l in [&link, &chain] {
        assert!(l.symlink_metadata().unwrap().file_type().is_symlink(), "{} is still a link", l.display());
    }
    // A dangling link: its target is created.
    let dangling = dir.join("dangling.txt");
    symlink(dir.join("made.txt"), &dangling).unwrap();
    output::write(&dangling, "x", b"made").unwrap();
    assert_eq!(std::fs::read(dir.join("made.txt")).unwrap(), b"made");
    assert!(dangling.symlink_metadata().unwrap().file_type().is_symlink());
    // A loop is refused.
    let (a, b) = (dir.join("a"), dir.join("b"));
    symlink(&b, &a).unwrap();
    symlink(&a, &b).unwrap();
    assert!(matches!(output::write(&a, "x", b"").unwrap_err(), OutputError::LinkLoop { .. }));
    assert!(entries(&dir).iter().all(|n| !n.contains(".partial-")), "{:?}", entries(&dir));
}

#[test]
fn a_fifo_a_socket_and_a_directory_are_refused_without_blocking() {
    let dir = common::scratch("out-special");
    let fifo = dir.join("fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let sock_path = dir.join("sock");
    let _sock = std::os::unix::net::UnixListener::bind(&sock_path).unwrap();
    let sub = dir.join("sub");
    std::fs::create_dir(&sub).unwrap();
    let link_to_fifo = dir.join("to-fifo");
    symlink(&fifo, &link_to_fifo).unwrap();
    let t0 = Instant::now();
    for (p, kind) in [(&fifo, "a FIFO"), (&sock_path, "a socket"), (&sub, "a directory"), (&link_to_fifo, "a FIFO")] {
        let e = output::write(p, "log", b"data").unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, OutputError::NotRegular { .. }), "{msg}");
        assert!(msg.starts_with("`log`: ") && msg.contains(kind), "{msg}");
        assert!(msg.contains("regular file"), "says what is accepted: {msg}");
    }
    assert!(t0.elapsed() < Duration::from_secs(5), "nothing blocked");
    assert!(fifo.symlink_metadata().unwrap().file_type().is_fifo());
    assert!(sock_path.symlink_metadata().unwrap().file_type().is_socket());
    assert!(sub.is_dir() && entries(&sub).is_empty());
    assert_eq!(entries(&dir), ["fifo", "sock", "sub", "to-fifo"]);
    // A device, when there is one to try (refused by type: never opened, never replaced).
    let null = Path::new("/dev/null");
    if null.exists() {
        let e = AtomicFile::create(null, "log").unwrap_err();
        assert!(e.to_string().contains("a character device"), "{e}");
        assert!(null.metadata().unwrap().file_type().is_char_device());
    }
}

#[test]
fn the_mcap_logger_follows_the_same_rule() {
    let dir = common::scratch("out-logger");
    let sc = Scenario::builtin("circle").unwrap();
    let opts = RunOptions { duration: Some(0.2), ..RunOptions::default() };
    // Through a link.
    let target = dir.join("real.mcap");
    let link = dir.join("run.mcap");
    symlink(&target, &link).unwrap();
    let mut log = McapLogger::create(&link, &LogOptions::default()).unwrap();
    assert!(!target.exists(), "nothing at the target before the log is finished");
    run_observed(&sc, "pd", &opts, &mut log).unwrap();
    drop(log);
    assert!(link.symlink_metadata().unwrap().file_type().is_symlink());
    assert_eq!(common::read(&target).count("/controller/state"), 21);
    // A FIFO: refused at create, naming it.
    let fifo = dir.join("fifo.mcap");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let e = McapLogger::create(&fifo, &LogOptions::default()).unwrap_err();
    assert!(e.to_string().contains("fifo.mcap") && e.to_string().contains("a FIFO"), "{e}");
    assert!(fifo.symlink_metadata().unwrap().file_type().is_fifo());
    assert_eq!(entries(&dir), ["fifo.mcap", "real.mcap", "run.mcap"]);
}

#[test]
fn stale_partials_of_dead_processes_go_on_the_next_commit() {
    let dir = common::scratch("out-stale");
    let target = dir.join("run.mcap");
    // PIDs above Linux's maximum (4194304) never run; our own parent does.
    let dead = dir.join(".run.mcap.partial-4194399");
    let other_target = dir.join(".other.mcap.partial-4194399");
    let alive = dir.join(format!(".run.mcap.partial-{}", std::os::unix::process::parent_id()));
    for p in [&dead, &other_target, &alive] {
        std::fs::write(p, b"partial").unwrap();
    }
    output::write(&target, "x", b"done").unwrap();
    assert!(!dead.exists(), "a dead process's partial of the same output is removed");
    assert!(other_target.exists(), "another output's partial is left alone");
    assert!(alive.exists(), "a running process's partial is left alone");
}
