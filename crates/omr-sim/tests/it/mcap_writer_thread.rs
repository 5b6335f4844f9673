//! The log's writer thread: the file is the one the simulation's thread writes, byte for
//! byte; a write error or a panic on the writer becomes the run's error (naming the
//! destination), never a lost log; a logger dropped by a failed run still finishes its file.

use crate::common;

use std::io::{self, Cursor, Seek, SeekFrom, Write};
use std::sync::{Arc, Mutex};

use common::{read, scratch};
use omr_sim::logging::{LogOptions, McapLogger};
use omr_sim::{Observer, RunError, RunOptions, Scenario, Simulation, run_observed};

fn short(seconds: f64) -> RunOptions {
    RunOptions { duration: Some(seconds), ..RunOptions::default() }
}

#[test]
fn the_writer_thread_writes_the_same_bytes_as_the_simulations_thread() {
    let dir = scratch("writer-thread-same");
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let mut files = Vec::new();
    for writer_thread in [true, false] {
        let path = dir.join(format!("thread-{writer_thread}.mcap"));
        let mut log = McapLogger::create(&path, &LogOptions { writer_thread, ..LogOptions::default() }).unwrap();
        run_observed(&sc, "pd", &short(2.5), &mut log).unwrap();
        drop(log);
        files.push(std::fs::read(&path).unwrap());
    }
    assert!(files[0] == files[1], "the two files differ ({} and {} bytes)", files[0].len(), files[1].len());
    // And the file is whole: 100 Hz over 2.5 s and t = 0.
    let log = read(&dir.join("thread-true.mcap"));
    assert_eq!(log.count("/controller/state"), 251);
}

/// A seekable sink that fails (an I/O error, or a panic once) after `limit` bytes.
struct Failing {
    inner: Cursor<Vec<u8>>,
    limit: u64,
    panic: bool,
    panicked: Arc<Mutex<bool>>,
}

impl Write for Failing {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if self.inner.position() + buf.len() as u64 > self.limit {
            let mut done = self.panicked.lock().unwrap();
            if self.panic && !*done {
                // Once: mcap finishes the file when its writer is dropped during the unwinding,
                // and a second panic would abort the test.
                *done = true;
                drop(done);
                panic!("sink exploded (test)");
            }
            return Err(io::Error::other("disk full (test)"));
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Seek for Failing {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.inner.seek(pos)
    }
}

fn failing(panic: bool) -> Failing {
    // Past the header and the schemas, within the first seconds of a 100 Hz log (about 60 kB/s).
    Failing { inner: Cursor::new(Vec::new()), limit: 40_000, panic, panicked: Arc::default() }
}

#[test]
fn a_write_error_of_the_writer_is_the_runs_error() {
    let sc = Scenario::builtin("paper-fig4").unwrap();
    for writer_thread in [true, false] {
        let opts = LogOptions { writer_thread, ..LogOptions::default() };
        let mut log = McapLogger::with_writer(failing(false), "/test/sink.mcap", &opts).unwrap();
        let err = run_observed(&sc, "pd", &short(10.0), &mut log).unwrap_err();
        let RunError::Output { path, reason, .. } = &err else { panic!("writer_thread {writer_thread}: {err:?}") };
        assert_eq!(path, std::path::Path::new("/test/sink.mcap"), "{err}");
        assert!(reason.contains("disk full (test)"), "writer_thread {writer_thread}: {err}");
    }
}

#[test]
fn a_panic_of_the_writer_thread_is_the_runs_error() {
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let mut log = McapLogger::with_writer(failing(true), "/test/panic.mcap", &LogOptions::default()).unwrap();
    let err = run_observed(&sc, "pd", &short(10.0), &mut log).unwrap_err();
    assert!(matches!(err, RunError::Output { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("/test/panic.mcap") && msg.contains("panicked") && msg.contains("sink exploded"), "{msg}");
}

/// Fails the run after `at` steps (like a diverged simulation would).
struct FailAt(u64);

impl Observer for FailAt {
    fn step(&mut self, sim: &Simulation<'_>) -> Result<(), RunError> {
        if sim.record().step >= self.0 { Err(RunError::output("/test/fail", "stop here")) } else { Ok(()) }
    }
}

#[test]
fn a_logger_dropped_by_a_failed_run_finishes_its_file() {
    let dir = scratch("writer-thread-drop");
    let sc = Scenario::builtin("paper-fig4").unwrap();
    for writer_thread in [true, false] {
        let path = dir.join(format!("dropped-{writer_thread}.mcap"));
        let log = McapLogger::create(&path, &LogOptions { writer_thread, ..LogOptions::default() }).unwrap();
        // The logger sees step 1500 (1.5 s), then the run fails, half a second after a flush.
        let mut obs = (log, FailAt(1500));
        let err = run_observed(&sc, "pd", &short(10.0), &mut obs).unwrap_err();
        assert!(err.to_string().contains("stop here"), "{err}");
        drop(obs);
        // The strict reader (summary, end magic) reads it, and nothing gathered is lost:
        // every 10 ms sample from 0 to 1.5 s.
        let log = read(&path);
        let states = log.get("/controller/state");
        assert_eq!(states.len(), 151, "writer_thread {writer_thread}");
        assert_eq!(states.last().unwrap().log_time, 1_500_000_000);
        assert_eq!(log.count("/tf"), 2 * 151);
    }
}
