//! A run killed mid-way (the binary started here and sent SIGKILL) leaves a log whose
//! messages up to its last flush all read back with a linear reader that needs neither the
//! summary nor the end magic: every sample from t = 0 on, without a gap. The log is written
//! to `.run.mcap.partial-PID` and renamed onto `run.mcap` only when the run ends, so a
//! killed run leaves the partial file (and `run.mcap`, if any, as it was).

use crate::common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{read_tolerant, scratch};

#[test]
fn a_killed_run_keeps_every_message_up_to_its_last_flush() {
    let dir = scratch("killed");
    // paper-fig4 lengthened to an hour: on a quiet machine the 100 s run itself takes about a
    // second, less than the test may need to see 2 s on disk, and would finish unkilled.
    let toml = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../omr-sim/scenarios/paper-fig4.toml"))
        .expect("the built-in scenario file");
    assert!(toml.contains("\nduration = 100.0\n"), "paper-fig4.toml changed: adapt this test");
    let long = dir.join("long.toml");
    std::fs::write(&long, toml.replace("\nduration = 100.0\n", "\nduration = 3600.0\n")).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_omr-sim"))
        .arg("run")
        .arg(&long)
        .args(["--controller", "pd", "--out"])
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start omr-sim");
    let path = dir.join("paper-fig4").join(format!(".run.mcap.partial-{}", child.id()));
    // Wait until at least 2 simulated seconds are on disk (two flushes after t = 0).
    let t0 = Instant::now();
    let mut seen = 0;
    while t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(200));
        if let Ok(buf) = std::fs::read(&path) {
            if buf.len() > 8 {
                seen = read_tolerant(&buf).count("/controller/state");
                if seen > 250 {
                    break;
                }
            }
        }
        if let Ok(Some(status)) = child.try_wait() {
            panic!("omr-sim ended before it was killed: {status}");
        }
    }
    assert!(seen > 250, "the log never held 2 s of samples");
    child.kill().expect("kill");
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run was killed, not finished");

    assert!(!dir.join("paper-fig4").join("run.mcap").exists(), "a killed run commits nothing");
    let buf = std::fs::read(&path).unwrap();
    // Not a finished file: the strict reader (end magic, summary) refuses it...
    assert!(buf.len() > 16 && &buf[buf.len() - 8..] != mcap::MAGIC, "the file has its end magic");
    assert!(mcap::MessageStream::new(&buf).unwrap().any(|m| m.is_err()), "the strict reader reads it whole");
    // ...the linear one reads every sample from t = 0 on, 10 ms apart, with no gap.
    let log = read_tolerant(&buf);
    let states = log.get("/controller/state");
    assert!(states.len() > 250, "{} samples", states.len());
    for (k, m) in states.iter().enumerate() {
        assert_eq!(m.log_time, k as u64 * 10_000_000, "sample {k}");
        common::assert_no_null("/controller/state", &m.json);
    }
    // Whole seconds are on disk: the samples end at a flush (a whole simulated second) or
    // later, and the other periodic channels have as many samples.
    let last = states.last().unwrap().log_time;
    assert!(last >= 2_000_000_000, "last sample at {last} ns");
    assert_eq!(log.count("/wheels"), states.len());
    assert_eq!(log.count("/tf"), 2 * states.len());
    assert!(log.count("/robot/path") >= 3);
    assert!(log.count("/log") >= 1);
}
