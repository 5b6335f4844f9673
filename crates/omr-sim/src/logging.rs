//! MCAP logs for Foxglove: an [`Observer`] of the runner that writes what it sees.
//!
//! ```no_run
//! use omr_sim::{RunOptions, Scenario, logging};
//!
//! let sc = Scenario::builtin("paper-fig4")?;
//! let run = logging::run_scenario(&sc, "rbf", &RunOptions::default(), Some("run.mcap".as_ref()))?;
//! println!("{:.2} mm", run.metrics.position_rms_after * 1e3);
//! # Ok::<(), omr_sim::RunError>(())
//! ```
//!
//! The logger never steps the simulation: [`crate::runner::run_observed`] owns the loop and
//! shows every step to the logger ([`Simulation::record`]), so a logged run is the same run
//! as an unlogged one, bit for bit. Channels (JSON messages, `jsonschema` schemas, the
//! schema name is the schema file's `title`):
//!
//! | topic | schema | when |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransform` | every log tick: `world -> base_link` (robot) and `world -> reference` |
//! | `/robot/pose`, `/reference/pose` | `foxglove.PoseInFrame` | every log tick |
//! | `/robot/path` | `foxglove.PosesInFrame` | every flush: the last [`ROBOT_PATH_SPAN`] s of the path, a pose every 0.1 s |
//! | `/reference/path` | `foxglove.PosesInFrame` | at `t = 0` and every 10 s: the whole reference, a pose every 0.1 s |
//! | `/scene` | `foxglove.SceneUpdate` | every flush: footprint and wheels (frame-locked to `base_link`), walls and floor regions (`world`) |
//! | `/controller/state` | `omr.ControllerState` | every log tick: `e`, `s`, `tau` and its terms, `w_norm`, awake neurons, fault bits |
//! | `/wheels` | `omr.Wheels` | every log tick: torque, speed, slip, normal load per wheel |
//! | `/disturbance` | `omr.Disturbance` | every log tick: the injected wrench |
//! | `/log` | `foxglove.Log` | start and end, scenario events, saturation and slip starting or ending, fault bits changing, refused control steps |
//!
//! A log tick is every [`LogOptions::rate`] Hz of simulated time (rounded to whole physics
//! steps), the first at `t = 0`. Log times are the simulated time in nanoseconds from 0.
//! A metadata record `omr-sim` holds the scenario (as TOML), the controller and its
//! overrides, the seed and the timing.
//!
//! Durability: messages go into zstd-compressed chunks; at least once per simulated second
//! ([`LogOptions::flush_every`]) the chunk is closed and written to the file, so a run that
//! is killed keeps everything up to its last completed flush (read it with a linear reader
//! that does not need the summary, e.g. `mcap::MessageStream` with `IgnoreEndMagic`). The
//! encoding and the writing run on a thread of the logger's own ([`LogOptions::writer_thread`],
//! see [`McapLogger`]), at most two flushes behind the simulation: a killed run loses at
//! most its last two flush intervals (two simulated seconds by default), one without the
//! writer thread.
//!
//! Numbers are written to [`DIGITS`] significant digits (relative error at most 5e-9, for
//! magnitudes from about 1e-14 to 1e31, the rest as they are; the time stamps and `t`
//! exactly). JSON never holds NaN (serde_json would write `null`): a non-finite value is
//! written as 0 (NaN) or `±f64::MAX` (infinities), and a warning goes to `/log` once per run.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde::Serialize;
use serde_json::json;

use crate::disturbance::{Action, WheelFault};
use crate::robot::{MAX_WHEELS, Robot, WheelGeometry};
use crate::runner::{Observer, Run, RunError, RunOptions, Simulation, StepRecord, run_observed};
use crate::scenario::Scenario;

mod json;

pub use json::DIGITS;
use json::{Num, Tick, Time, WheelRow, fault_str, nanos};

/// How to log.
#[derive(Clone, Debug, PartialEq)]
pub struct LogOptions {
    /// Log rate, Hz (default 100). `0` logs every physics step (full rate); a rate above
    /// the physics rate is the physics rate.
    pub rate: f64,
    /// Longest simulated time between two writes to the file, s (default 1; in (0, 1]).
    pub flush_every: f64,
    /// zstd level of the chunks (default 1, the fastest; 1 to 19). zstd is about half of
    /// the logging's CPU at level 1; level 3 made the file 8 % smaller for about 15 % more
    /// logging cost (measured with the earlier serde encoder; BENCHMARKS.md "MCAP log").
    pub compression_level: u32,
    /// Encode (JSON) and write (zstd chunks) on a thread of the logger's own, fed at every
    /// flush through a bounded channel (default true). With a core to spare this takes most
    /// of the logging off the simulation's thread; false does it all in the caller's thread
    /// (for runs already filling every core, and to measure the logging's CPU cost). The
    /// file is the same byte for byte either way.
    pub writer_thread: bool,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self { rate: 100.0, flush_every: 1.0, compression_level: 1, writer_thread: true }
    }
}

impl LogOptions {
    /// Checks every field (the error names it).
    pub fn validate(&self) -> Result<(), RunError> {
        let bad = |field: &str, reason: &str| {
            Err(RunError::Scenario(crate::ScenarioError::Invalid {
                field: field.to_string(),
                reason: reason.to_string(),
                line: None,
                column: None,
            }))
        };
        if !(self.rate.is_finite() && self.rate >= 0.0) {
            return bad("log_rate", "must be finite and >= 0 (0: every physics step)");
        }
        if !(self.flush_every.is_finite() && self.flush_every > 0.0 && self.flush_every <= 1.0) {
            return bad("flush_every", "must be in (0, 1] s");
        }
        if !(1..=19).contains(&self.compression_level) {
            return bad("compression_level", "must be 1 to 19");
        }
        Ok(())
    }

    /// Physics steps between two log ticks, for a physics step `dt`.
    pub fn every(&self, dt: f64) -> u64 {
        if self.rate > 0.0 { ((1.0 / (self.rate * dt)).round() as u64).max(1) } else { 1 }
    }
}

/// Runs `scenario` with the built-in `controller` and, when `log` is given, writes the MCAP
/// log there at the default [`LogOptions`]. The run is the one [`crate::run`] gives.
pub fn run_scenario(
    scenario: &Scenario,
    controller: &str,
    opts: &RunOptions,
    log: Option<&Path>,
) -> Result<Run, RunError> {
    match log {
        Some(path) => {
            let mut logger = McapLogger::create(path, &LogOptions::default())?;
            run_observed(scenario, controller, opts, &mut logger)
        }
        None => Ok(crate::run(scenario, controller, opts)?),
    }
}

/// Span of the robot path republished at every flush, s.
pub const ROBOT_PATH_SPAN: f64 = 30.0;
/// Simulated time between two poses of the published paths, s.
const PATH_STEP: f64 = 0.1;
/// Simulated time between two publications of the reference path, s.
const REFERENCE_PATH_EVERY: f64 = 10.0;

/// The schemas, embedded at build time: (file title, bytes).
const SCHEMAS: [(&str, &[u8]); 8] = [
    ("foxglove.FrameTransform", include_bytes!("../schemas/foxglove.FrameTransform.json")),
    ("foxglove.PoseInFrame", include_bytes!("../schemas/foxglove.PoseInFrame.json")),
    ("foxglove.PosesInFrame", include_bytes!("../schemas/foxglove.PosesInFrame.json")),
    ("foxglove.SceneUpdate", include_bytes!("../schemas/foxglove.SceneUpdate.json")),
    ("foxglove.Log", include_bytes!("../schemas/foxglove.Log.json")),
    ("omr.ControllerState", include_bytes!("../schemas/omr.ControllerState.json")),
    ("omr.Wheels", include_bytes!("../schemas/omr.Wheels.json")),
    ("omr.Disturbance", include_bytes!("../schemas/omr.Disturbance.json")),
];

/// Every topic with its schema name (registered in this order).
pub const TOPICS: [(&str, &str); 10] = [
    ("/tf", "foxglove.FrameTransform"),
    ("/robot/pose", "foxglove.PoseInFrame"),
    ("/reference/pose", "foxglove.PoseInFrame"),
    ("/robot/path", "foxglove.PosesInFrame"),
    ("/reference/path", "foxglove.PosesInFrame"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/controller/state", "omr.ControllerState"),
    ("/wheels", "omr.Wheels"),
    ("/disturbance", "omr.Disturbance"),
    ("/log", "foxglove.Log"),
];

/// The bytes of the schema called `name` (a file's `title`), for readers and tests.
pub fn schema(name: &str) -> Option<&'static [u8]> {
    SCHEMAS.iter().find(|(n, _)| *n == name).map(|(_, b)| *b)
}

const TF: usize = 0;
const ROBOT_POSE: usize = 1;
const REFERENCE_POSE: usize = 2;
const ROBOT_PATH: usize = 3;
const REFERENCE_PATH: usize = 4;
const SCENE: usize = 5;
const STATE: usize = 6;
const WHEELS: usize = 7;
const DISTURBANCE: usize = 8;
const LOG: usize = 9;

/// foxglove.LogLevel values.
const INFO: u8 = 2;
const WARNING: u8 = 3;

/// Writes the MCAP log of a run (see the module docs). Create it, hand it to
/// [`run_observed`]; it finishes the file when the run ends.
///
/// The simulation's thread only gathers the messages: a log tick copies its numbers
/// (non-finite ones replaced) into a reused buffer, allocating nothing. At every flush the
/// batch since the last goes to the encoder, which writes the JSON (rounded to [`DIGITS`];
/// the per-tick messages by hand, see `json.rs`), compresses the chunk and writes it; the
/// emptied batch comes back to be filled again. With [`LogOptions::writer_thread`] the encoder runs
/// on a thread of its own behind a channel of one batch: the file lags the simulation by
/// at most two flushes (one batch queued, one being written), the memory held is bounded by
/// two batches, and an error or a panic of the writer ends the run with a
/// [`RunError::Output`] at the next flush or at the end. Dropped unfinished (a run that
/// failed), the logger hands over what it holds, waits for the writer and finishes the file.
pub struct McapLogger {
    path: PathBuf,
    opts: LogOptions,
    sink: Option<Sink>,
    /// The messages since the last flush, in order.
    batch: Batch,
    /// Physics steps between two log ticks, flushes, robot path points, reference paths.
    every: Every,
    flush: Every,
    path_points: Every,
    reference_path: Every,
    robot_path: Vec<(f64, [f64; 3])>,
    events: Vec<(f64, String)>,
    next_event: usize,
    saturated: bool,
    slipping: bool,
    faults: u16,
    rejected: bool,
    warned_nonfinite: bool,
    nonfinite: bool,
    /// The file of [`McapLogger::create`], renamed onto its path when the log is finished.
    out: Option<crate::output::AtomicFile>,
}

impl core::fmt::Debug for McapLogger {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("McapLogger").field("path", &self.path).field("opts", &self.opts).finish_non_exhaustive()
    }
}

/// Where the encoder writes: a file, or any seekable byte sink handed to
/// [`McapLogger::with_writer`].
trait Output: Write + Seek + Send {}
impl<W: Write + Seek + Send> Output for W {}

/// One record for the encoder, in file order.
enum Job {
    /// A message on channel slot `ch` at simulated time `t`.
    Message {
        ch: usize,
        t: f64,
        body: Body,
    },
    /// The per-tick messages of the batch's next [`Tick`].
    Tick,
    /// The scene that [`Body::Scene`] publishes.
    Scene(Box<serde_json::Value>),
    Metadata(Metadata),
    /// Close the chunk and write it out.
    Flush,
}

/// What goes to the encoder at a flush: the jobs, and the ticks they refer to in order.
/// The encoder empties it and hands it back, so its buffers are reused.
#[derive(Default)]
struct Batch {
    jobs: Vec<Job>,
    ticks: Vec<Tick>,
}

/// A message other than the per-tick ones, before serialization.
enum Body {
    /// foxglove.PosesInFrame of planar poses `[x, y, yaw]` in `world`.
    Path(Vec<[f64; 3]>),
    Log(LogMsg),
    /// foxglove.SceneUpdate: the scene of the last [`Job::Scene`], stamped with the message's time.
    Scene,
}

/// The mcap writer with the channel ids and sequence numbers: serializes and writes jobs.
struct Encoder {
    path: PathBuf,
    writer: Writer<Box<dyn Output>>,
    channels: [u16; 10],
    sequence: [u32; 10],
    buf: Vec<u8>,
    scene: Option<serde_json::Value>,
}

impl Encoder {
    /// The error with its causes (mcap's I/O error says only "I/O error from writing"; the
    /// cause says which).
    fn err(&self, e: impl std::error::Error + Send + Sync + 'static) -> RunError {
        let mut reason = e.to_string();
        let mut cause = e.source();
        while let Some(c) = cause {
            reason.push_str(": ");
            reason.push_str(&c.to_string());
            cause = c.source();
        }
        RunError::Output { path: self.path.clone(), reason, source: Some(Box::new(e)) }
    }

    /// Writes the batch's records and empties it.
    fn run(&mut self, batch: &mut Batch) -> Result<(), RunError> {
        let mut ticks = batch.ticks.iter();
        for job in batch.jobs.drain(..) {
            match job {
                Job::Message { ch, t, body } => {
                    self.buf.clear();
                    match &body {
                        Body::Path(poses) => json::poses_in_frame(&mut self.buf, t, poses),
                        Body::Log(m) => serde_json::to_writer(&mut self.buf, m).map_err(|e| self.err(e))?,
                        Body::Scene => {
                            let ts = serde_json::to_value(Time::at(t)).map_err(|e| self.err(e))?;
                            let scene = self.scene.get_or_insert_with(|| json!({"deletions": [], "entities": []}));
                            for e in scene["entities"].as_array_mut().into_iter().flatten() {
                                e["timestamp"] = ts.clone();
                            }
                            serde_json::to_writer(&mut self.buf, scene).map_err(|e| self.err(e))?;
                        }
                    }
                    self.write(ch, t)?;
                }
                Job::Tick => {
                    let Some(k) = ticks.next() else {
                        return Err(RunError::output(&self.path, "internal: a tick job without its numbers"));
                    };
                    let t = k.t;
                    for (child, q) in [("base_link", &k.q), ("reference", &k.q_d)] {
                        self.buf.clear();
                        json::frame_transform(&mut self.buf, t, child, q);
                        self.write(TF, t)?;
                    }
                    for (ch, q) in [(ROBOT_POSE, &k.q), (REFERENCE_POSE, &k.q_d)] {
                        self.buf.clear();
                        json::pose_in_frame(&mut self.buf, t, q);
                        self.write(ch, t)?;
                    }
                    type Encode = fn(&mut Vec<u8>, &Tick);
                    let encoders: [(usize, Encode); 3] =
                        [(STATE, json::controller_state), (WHEELS, json::wheels), (DISTURBANCE, json::disturbance)];
                    for (ch, encode) in encoders {
                        self.buf.clear();
                        encode(&mut self.buf, k);
                        self.write(ch, t)?;
                    }
                }
                Job::Scene(scene) => self.scene = Some(*scene),
                Job::Metadata(m) => {
                    let res = self.writer.write_metadata(&m);
                    res.map_err(|e| self.err(e))?;
                }
                Job::Flush => {
                    let res = self.writer.flush();
                    res.map_err(|e| self.err(e))?;
                }
            }
        }
        batch.ticks.clear();
        Ok(())
    }

    /// The message in `buf` on channel slot `ch` at `t`.
    fn write(&mut self, ch: usize, t: f64) -> Result<(), RunError> {
        let header = MessageHeader {
            channel_id: self.channels[ch],
            sequence: self.sequence[ch],
            log_time: nanos(t),
            publish_time: nanos(t),
        };
        self.sequence[ch] = self.sequence[ch].wrapping_add(1);
        let res = self.writer.write_to_known_channel(&header, &self.buf);
        res.map_err(|e| self.err(e))
    }

    /// Summary, footer, end magic, and the bytes out of every buffer.
    fn finish(mut self) -> Result<(), RunError> {
        let res = self.writer.finish();
        res.map_err(|e| self.err(e))?;
        let path = core::mem::take(&mut self.path);
        let mut inner = self.writer.into_inner();
        inner.flush().map_err(|e| RunError::io(&path, e))
    }
}

/// The encoder, in the caller's thread or on its own.
enum Sink {
    Inline(Box<Encoder>),
    /// `back` returns the emptied batches.
    Thread {
        tx: SyncSender<Batch>,
        back: Receiver<Batch>,
        handle: JoinHandle<Result<(), RunError>>,
    },
}

impl McapLogger {
    /// A log to `path`, by the rule of [`crate::output`]: written to `.NAME.partial-PID`
    /// beside it and renamed onto `path` when the log is finished (also when a failed run
    /// drops the logger: the log of what was gathered is kept); a symbolic link is written
    /// through, a directory, FIFO, socket or device refused before anything is opened.
    /// Errors name the path; a bad option names the field.
    pub fn create(path: &Path, opts: &LogOptions) -> Result<Self, RunError> {
        opts.validate()?;
        let out = crate::output::AtomicFile::create(path, "log")?;
        let file: File = out.try_clone()?;
        let mut logger = Self::with_writer(BufWriter::new(file), path, opts)?;
        logger.out = Some(out);
        Ok(logger)
    }

    /// Writes the log to `out` (any seekable byte sink, e.g. a `Cursor<Vec<u8>>` or a
    /// buffered file) instead of a file of its own; `name` stands for it in error messages.
    pub fn with_writer(
        out: impl Write + Seek + Send + 'static,
        name: impl Into<PathBuf>,
        opts: &LogOptions,
    ) -> Result<Self, RunError> {
        let path = name.into();
        opts.validate()?;
        let out: Box<dyn Output> = Box::new(out);
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(opts.compression_level)
            // In the encoder's thread: mcap's default (a worker per physical core) competes
            // with the simulation for the cores and costs more than it saves on chunks this
            // small, and `compare` already runs one simulation per core.
            .compression_threads(0)
            .library(concat!("omr-sim ", env!("CARGO_PKG_VERSION")))
            // Chunks are closed by the flushes (at least every simulated second).
            .chunk_size(None)
            .create(out)
            .map_err(|e| RunError::io(&path, e))?;
        let mut schema_ids = BTreeMap::new();
        for (name, data) in SCHEMAS {
            let id = writer.add_schema(name, "jsonschema", data).map_err(|e| RunError::io(&path, e))?;
            schema_ids.insert(name, id);
        }
        let mut channels = [0; 10];
        let no_meta = BTreeMap::new();
        for (slot, (topic, schema)) in TOPICS.iter().enumerate() {
            let id = writer.add_channel(schema_ids[schema], topic, "json", &no_meta);
            channels[slot] = id.map_err(|e| RunError::io(&path, e))?;
        }
        let encoder = Box::new(Encoder {
            path: path.clone(),
            writer,
            channels,
            sequence: [0; 10],
            buf: Vec::with_capacity(4096),
            scene: None,
        });
        let sink = if opts.writer_thread {
            // One batch queued while one is written: the simulation waits only when the
            // writer falls two flushes behind.
            let (tx, rx) = sync_channel::<Batch>(1);
            // Two emptied batches can wait to be reused; more are dropped (never blocks).
            let (back_tx, back) = sync_channel::<Batch>(2);
            let handle = std::thread::Builder::new()
                .name("omr-sim mcap".into())
                .spawn(move || {
                    let mut enc = encoder;
                    for mut batch in rx {
                        enc.run(&mut batch)?;
                        let _ = back_tx.try_send(batch);
                    }
                    // The sender is gone: the run ended (or the logger was dropped).
                    enc.finish()
                })
                .map_err(|e| RunError::output(&path, format!("cannot start the log writer thread: {e}")))?;
            Sink::Thread { tx, back, handle }
        } else {
            Sink::Inline(encoder)
        };
        Ok(Self {
            path,
            opts: opts.clone(),
            sink: Some(sink),
            batch: Batch::default(),
            every: Every::new(1),
            flush: Every::new(1),
            path_points: Every::new(1),
            reference_path: Every::new(1),
            robot_path: Vec::new(),
            events: Vec::new(),
            next_event: 0,
            saturated: false,
            slipping: false,
            faults: 0,
            rejected: false,
            warned_nonfinite: false,
            nonfinite: false,
            out: None,
        })
    }

    fn err(&self, e: impl core::fmt::Display) -> RunError {
        RunError::output(&self.path, e)
    }

    /// Queues `body` on channel slot `ch` at `t`.
    fn publish(&mut self, ch: usize, t: f64, body: Body) -> Result<(), RunError> {
        if self.sink.is_none() {
            return Err(self.err("the log is already finished"));
        }
        self.batch.jobs.push(Job::Message { ch, t, body });
        Ok(())
    }

    /// Hands the pending jobs to the encoder (and runs them, inline).
    fn deliver(&mut self) -> Result<(), RunError> {
        let sent = match &mut self.sink {
            None => return Err(self.err("the log is already finished")),
            Some(Sink::Inline(enc)) => return enc.run(&mut self.batch),
            Some(Sink::Thread { tx, back, .. }) => {
                let empty = back.try_recv().unwrap_or_default();
                tx.send(core::mem::replace(&mut self.batch, empty)).is_ok()
            }
        };
        if sent {
            Ok(())
        } else {
            // The writer stopped: its error is the run's.
            Err(self.close().err().unwrap_or_else(|| self.err("the log writer thread stopped early")))
        }
    }

    /// Finishes the file: inline, or by closing the channel and waiting for the writer.
    fn close(&mut self) -> Result<(), RunError> {
        match self.sink.take() {
            None => Err(self.err("the log is already finished")),
            Some(Sink::Inline(enc)) => enc.finish(),
            Some(Sink::Thread { tx, handle, .. }) => {
                drop(tx);
                match handle.join() {
                    Ok(res) => res,
                    Err(panic) => {
                        let why = panic
                            .downcast_ref::<&str>()
                            .map(|s| s.to_string())
                            .or_else(|| panic.downcast_ref::<String>().cloned())
                            .unwrap_or_else(|| "no message".to_string());
                        Err(self.err(format!("the log writer thread panicked: {why}")))
                    }
                }
            }
        }
    }

    fn log(&mut self, t: f64, level: u8, message: String) -> Result<(), RunError> {
        let msg = LogMsg { timestamp: Time::at(t), level, message, name: "omr-sim", file: "runner", line: 0 };
        self.publish(LOG, t, Body::Log(msg))
    }

    /// A finite value as it is (rounded to [`DIGITS`] significant digits when written, on
    /// the writer thread), or the documented substitute for a non-finite one (and a flag for
    /// the warning).
    fn fin(&mut self, x: f64) -> f64 {
        if x.is_finite() {
            x
        } else {
            self.nonfinite = true;
            if x.is_nan() { 0.0 } else { x.signum() * f64::MAX }
        }
    }

    fn fin3(&mut self, x: [f64; 3]) -> [f64; 3] {
        [self.fin(x[0]), self.fin(x[1]), self.fin(x[2])]
    }

    fn tick(&mut self, rec: &StepRecord<'_>) -> Result<(), RunError> {
        if self.sink.is_none() {
            return Err(self.err("the log is already finished"));
        }
        let t = rec.t;
        let st = rec.state;
        let (q_raw, q_d_raw): ([f64; 3], [f64; 3]) = (st.q.into(), rec.reference.q.into());
        let cmd = rec.command;
        let terms = &cmd.terms;
        let e = [q_d_raw[0] - q_raw[0], q_d_raw[1] - q_raw[1], omr_core::wrap_angle(q_d_raw[2] - q_raw[2])];
        let d: [f64; 3] = st.disturbance.into();
        let mut wheels = [WheelRow::default(); MAX_WHEELS];
        for (row, w) in wheels.iter_mut().zip(st.wheels()) {
            *row = WheelRow {
                command: self.fin(w.command),
                torque: self.fin(w.torque),
                speed: self.fin(w.speed),
                slip: self.fin(w.slip),
                slipping: w.slipping,
                normal: self.fin(w.normal),
                mu: self.fin(w.mu),
                force: self.fin(w.force),
                fault: w.fault,
            };
        }
        let tick = Tick {
            t,
            q: self.fin3(q_raw),
            q_d: self.fin3(q_d_raw),
            e: self.fin3(e),
            position_error: self.fin(e[0].hypot(e[1])),
            s: self.fin3(terms.s),
            s_norm: self.fin(rec.s_norm),
            tau: self.fin3(cmd.tau.into()),
            network: self.fin3(terms.network),
            feedback: self.fin3(terms.feedback),
            robust: self.fin3(terms.robust),
            pd: self.fin3(terms.pd),
            model: self.fin3(terms.model),
            allocation_scale: self.fin(st.allocation_scale),
            w_norm: self.fin(terms.w_norm),
            awake: terms.awake,
            faults: terms.faults,
            rejected: terms.rejected,
            wheels,
            wheel_count: st.wheel_count.min(MAX_WHEELS),
            disturbance: self.fin3(d),
            disturbance_norm: self.fin((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()),
        };
        self.batch.ticks.push(tick);
        self.batch.jobs.push(Job::Tick);

        // Events worth a line in /log: transitions seen at the log ticks.
        let saturated = st.allocation_scale < 1.0;
        if saturated != self.saturated {
            self.saturated = saturated;
            let m = if saturated {
                format!("wheel torques saturated: wrench scaled by {:.3}", st.allocation_scale)
            } else {
                "wheel torques within their limits again".to_string()
            };
            self.log(t, if saturated { WARNING } else { INFO }, m)?;
        }
        let slipping = st.wheels().iter().any(|w| w.slipping);
        if slipping != self.slipping {
            self.slipping = slipping;
            let m = if slipping {
                let which: Vec<String> =
                    st.wheels().iter().enumerate().filter(|(_, w)| w.slipping).map(|(i, _)| i.to_string()).collect();
                format!("wheel slip: wheel(s) {} at the traction limit", which.join(", "))
            } else {
                "no wheel slips".to_string()
            };
            self.log(t, if slipping { WARNING } else { INFO }, m)?;
        }
        if terms.faults != self.faults {
            self.faults = terms.faults;
            self.log(t, WARNING, format!("controller fault bits now {:#06x}", terms.faults))?;
        }
        if terms.rejected != self.rejected {
            self.rejected = terms.rejected;
            let m = if terms.rejected {
                "control step refused (non-finite measurement): zero wrench".to_string()
            } else {
                "control steps accepted again".to_string()
            };
            self.log(t, if terms.rejected { WARNING } else { INFO }, m)?;
        }
        if self.nonfinite && !self.warned_nonfinite {
            self.warned_nonfinite = true;
            self.log(t, WARNING, "non-finite value written as 0 (NaN) or +-f64::MAX (infinity)".to_string())?;
        }
        Ok(())
    }

    /// The `/scene` message at `t = 0`, built once: the encoder republishes it at every
    /// flush with the flush's time stamps.
    fn scene(robot: &Robot, scenario: &Scenario) -> serde_json::Value {
        let ts = Time::at(0.0);
        let color = |r: f64, g: f64, b: f64, a: f64| json!({"r": r, "g": g, "b": b, "a": a});
        let cube = |x: f64, y: f64, yaw: f64, sx: f64, sy: f64, sz: f64, c: serde_json::Value| json!({"pose": Pose::planar([x, y, yaw]), "size": V3 { x: Num(sx), y: Num(sy), z: Num(sz) }, "color": c});
        let [hl, hw] = robot.footprint;
        let mut cubes = vec![cube(0.0, 0.0, 0.0, 2.0 * hl, 2.0 * hw, 0.05, color(0.2, 0.45, 0.85, 0.8))];
        let r = robot.wheel.radius;
        // Each wheel as a box 2r long in its rolling plane, 0.4 r wide.
        for (x, y, yaw) in wheel_poses(robot) {
            cubes.push(cube(x, y, yaw, 2.0 * r, 0.4 * r, 2.0 * r, color(0.1, 0.1, 0.1, 1.0)));
        }
        // A nose showing the heading.
        cubes.push(cube(0.8 * hl, 0.0, 0.0, 0.2 * hl, 0.2 * hw, 0.06, color(0.95, 0.3, 0.1, 1.0)));
        let robot_entity = entity(ts, "base_link", "robot", true, cubes);
        let mut world = Vec::new();
        for w in &scenario.walls {
            world.push(cube(
                w.center[0],
                w.center[1],
                w.angle,
                2.0 * w.half_extents[0],
                2.0 * w.half_extents[1],
                0.3,
                color(0.5, 0.5, 0.5, 1.0),
            ));
        }
        let floors = scenario
            .floor
            .iter()
            .copied()
            .chain(scenario.events.iter().filter_map(|e| match &e.action {
                Action::FloorPatch { region } => Some(*region),
                _ => None,
            }))
            .collect::<Vec<_>>();
        for f in floors {
            let c = if f.mu_scale < 1.0 { color(0.6, 0.85, 1.0, 0.4) } else { color(0.7, 0.5, 0.3, 0.4) };
            world.push(cube(
                0.5 * (f.min[0] + f.max[0]),
                0.5 * (f.min[1] + f.max[1]),
                0.0,
                f.max[0] - f.min[0],
                f.max[1] - f.min[1],
                0.002,
                c,
            ));
        }
        let mut entities = vec![robot_entity];
        if !world.is_empty() {
            entities.push(entity(ts, "world", "world", false, world));
        }
        json!({"deletions": [], "entities": entities})
    }

    fn robot_path(&mut self, t: f64) -> Result<(), RunError> {
        let from = t - ROBOT_PATH_SPAN;
        let poses: Vec<[f64; 3]> =
            self.robot_path.iter().filter(|(tp, _)| *tp >= from - 1e-9).map(|(_, q)| *q).collect();
        self.publish(ROBOT_PATH, t, Body::Path(poses))?;
        // Keep only what the next publication can use.
        let keep_from = t + self.opts.flush_every - ROBOT_PATH_SPAN;
        self.robot_path.retain(|(tp, _)| *tp >= keep_from - 1e-9);
        Ok(())
    }

    /// A point of the robot path (non-finite coordinates replaced).
    fn path_point(&mut self, t: f64, q: [f64; 3]) {
        let q = self.fin3(q);
        self.robot_path.push((t, q));
    }

    fn reference_path(&mut self, t: f64, scenario: &Scenario, duration: f64) -> Result<(), RunError> {
        let n = (duration / PATH_STEP).ceil() as usize;
        let mut poses = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let q: [f64; 3] = scenario.reference.at((i as f64 * PATH_STEP).min(duration)).q.into();
            poses.push(self.fin3(q));
        }
        self.publish(REFERENCE_PATH, t, Body::Path(poses))
    }

    /// Closes the chunk: the batch goes to the encoder, which writes it out.
    fn flush(&mut self) -> Result<(), RunError> {
        self.batch.jobs.push(Job::Flush);
        self.deliver()
    }
}

impl Observer for McapLogger {
    fn start(&mut self, sim: &Simulation<'_>) -> Result<(), RunError> {
        let sc = sim.scenario();
        let dt = sim.dt();
        self.every = Every::new(self.opts.every(dt));
        // A flush every whole number of steps not longer than `flush_every` (1e-9: 1 / 1e-3 is 999.99...).
        self.flush = Every::new((self.opts.flush_every / dt * (1.0 + 1e-9)).floor() as u64);
        self.path_points = Every::new((PATH_STEP / dt).round() as u64);
        self.reference_path = Every::new((REFERENCE_PATH_EVERY / dt).round() as u64);
        let duration = sim.total_steps() as f64 * dt;
        let mut events: Vec<(f64, String)> = sc
            .events
            .iter()
            .filter(|e| e.at <= duration)
            .map(|e| (e.at, format!("event at {} s: {}", e.at, describe(&e.action))))
            .collect();
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.events = events;

        let scenario_toml = toml::to_string(sc).map_err(|e| self.err(format!("scenario as TOML: {e}")))?;
        let settings = serde_json::to_string(&sc.controller).map_err(|e| self.err(e))?;
        let robot = sc.robot();
        let robot_json = serde_json::to_string(&robot).map_err(|e| self.err(e))?;
        let mut metadata = BTreeMap::new();
        for (k, v) in [
            ("scenario", sc.name.clone()),
            ("scenario_toml", scenario_toml),
            ("controller", sim.controller_name().to_string()),
            ("controller_overrides", settings),
            ("robot", robot_json),
            ("seed", sim.seed().to_string()),
            ("dt", dt.to_string()),
            ("control_dt", sim.control_dt().to_string()),
            ("duration", duration.to_string()),
            ("log_rate", (1.0 / (self.every.period as f64 * dt)).to_string()),
            ("omr_sim_version", env!("CARGO_PKG_VERSION").to_string()),
        ] {
            metadata.insert(k.to_string(), v);
        }
        if self.sink.is_none() {
            return Err(self.err("the log is already finished"));
        }
        self.batch.jobs.push(Job::Metadata(Metadata { name: "omr-sim".into(), metadata }));

        let rec = sim.record();
        self.log(
            0.0,
            INFO,
            format!(
                "run started: scenario {}, controller {}, seed {}, {} s at dt = {} s",
                sc.name,
                sim.controller_name(),
                sim.seed(),
                duration,
                dt
            ),
        )?;
        self.reference_path(0.0, sc, duration)?;
        self.batch.jobs.push(Job::Scene(Box::new(Self::scene(&robot, sc))));
        self.publish(SCENE, 0.0, Body::Scene)?;
        self.path_point(0.0, rec.state.q.into());
        self.robot_path(0.0)?;
        self.tick(&rec)?;
        self.flush()
    }

    fn step(&mut self, sim: &Simulation<'_>) -> Result<(), RunError> {
        let rec = sim.record();
        let k = rec.step;
        while let Some(&(at, _)) = self.events.get(self.next_event) {
            // The plant applies it at the start of the first step starting at or after `at`
            // (within half a step): seen after that step.
            if (k - 1) as f64 * sim.dt() + 0.5 * sim.dt() < at {
                break;
            }
            let m = core::mem::take(&mut self.events[self.next_event].1);
            self.next_event += 1;
            self.log(rec.t, WARNING, m)?;
        }
        if self.path_points.due(k) {
            self.path_point(rec.t, rec.state.q.into());
        }
        if self.every.due(k) {
            self.tick(&rec)?;
        }
        if self.reference_path.due(k) {
            self.reference_path(rec.t, sim.scenario(), sim.total_steps() as f64 * sim.dt())?;
        }
        if self.flush.due(k) {
            self.robot_path(rec.t)?;
            self.publish(SCENE, rec.t, Body::Scene)?;
            self.flush()?;
        }
        Ok(())
    }

    fn finish(&mut self, run: &Run) -> Result<(), RunError> {
        let t = run.duration;
        let m = &run.metrics;
        self.log(
            t,
            INFO,
            format!(
                "run finished: position RMS {:.3} mm (after {} s: {:.3} mm), heading RMS after {:.3} mrad, ultimate ||s|| {:.5}",
                m.position_rms * 1e3,
                m.transient,
                m.position_rms_after * 1e3,
                m.heading_rms_after * 1e3,
                m.ultimate_s
            ),
        )?;
        self.deliver()?;
        self.close()?;
        match self.out.take() {
            Some(out) => out.commit().map(drop).map_err(RunError::from),
            None => Ok(()),
        }
    }
}

impl Drop for McapLogger {
    /// A run that failed: what was gathered still goes into the file, which is finished
    /// (errors here have nobody to go to; the run's own error is what the caller sees).
    fn drop(&mut self) {
        if self.sink.is_some() {
            let _ = self.deliver();
            if self.close().is_ok() {
                if let Some(out) = self.out.take() {
                    let _ = out.commit();
                }
            }
        }
        // Not finished (a write failed): the temporary file goes with `out`.
    }
}

fn describe(a: &Action) -> String {
    match a {
        Action::WheelFault { wheel, fault, detected_after } => match detected_after {
            Some(d) => format!("wheel {wheel} fault {}, reported after {d} s", fault_name(*fault)),
            None => format!("wheel {wheel} fault {}", fault_name(*fault)),
        },
        Action::AddPayload { payload } => format!("payload of {} kg put on", payload.mass),
        Action::DropPayload => "payload dropped".to_string(),
        Action::FloorPatch { region } => format!("floor patch (mu x {}) appears", region.mu_scale),
        other => format!("{other:?}"),
    }
}

/// A fault as `/log`'s event lines name it: `/wheels`' name, "none" said as a repair.
fn fault_name(f: WheelFault) -> &'static str {
    match f {
        WheelFault::None => "none (repaired)",
        other => fault_str(other),
    }
}

/// Wheel centers and rolling-plane headings in the chassis frame (the conventions of
/// [`WheelGeometry`]: mecanum front-left, front-right, rear-left, rear-right, rolling along
/// x; omni wheels rolling tangentially).
fn wheel_poses(robot: &Robot) -> Vec<(f64, f64, f64)> {
    match &robot.wheels {
        WheelGeometry::Mecanum { lx, ly } => {
            vec![(*lx, *ly, 0.0), (*lx, -*ly, 0.0), (-*lx, *ly, 0.0), (-*lx, -*ly, 0.0)]
        }
        WheelGeometry::Omni { angles_deg, distance } => angles_deg
            .iter()
            .map(|a| {
                let a = a.to_radians();
                (distance * a.cos(), distance * a.sin(), a + core::f64::consts::FRAC_PI_2)
            })
            .collect(),
    }
}

fn entity(ts: Time, frame: &str, id: &str, frame_locked: bool, cubes: Vec<serde_json::Value>) -> serde_json::Value {
    json!({
        "timestamp": ts, "frame_id": frame, "id": id, "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame_locked, "metadata": [], "arrows": [], "cubes": cubes, "spheres": [],
        "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": []
    })
}

#[derive(Clone, Copy, Debug, Serialize)]
struct V3 {
    x: Num,
    y: Num,
    z: Num,
}

#[derive(Clone, Copy, Debug, Serialize)]
struct Quat {
    x: Num,
    y: Num,
    z: Num,
    w: Num,
}

impl Quat {
    /// Rotation by `yaw` about z.
    fn yaw(yaw: f64) -> Self {
        let (s, c) = (0.5 * yaw).sin_cos();
        Self { x: Num(0.0), y: Num(0.0), z: Num(s), w: Num(c) }
    }
}

#[derive(Clone, Copy, Debug, Serialize)]
struct Pose {
    position: V3,
    orientation: Quat,
}

impl Pose {
    fn planar(q: [f64; 3]) -> Self {
        Self { position: V3 { x: Num(q[0]), y: Num(q[1]), z: Num(0.0) }, orientation: Quat::yaw(q[2]) }
    }
}

#[derive(Serialize)]
struct LogMsg {
    timestamp: Time,
    level: u8,
    message: String,
    name: &'static str,
    file: &'static str,
    line: u32,
}

/// Something due every `period` physics steps, at steps `period`, `2 period`, ... (a
/// comparison per step where `k % period` would divide).
#[derive(Clone, Copy, Debug)]
struct Every {
    period: u64,
    next: u64,
}

impl Every {
    fn new(period: u64) -> Self {
        let period = period.max(1);
        Self { period, next: period }
    }

    /// Whether it is due at step `k` (called with every step in turn).
    fn due(&mut self, k: u64) -> bool {
        if k < self.next {
            return false;
        }
        self.next += self.period;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_is_due_at_the_multiples_of_its_period() {
        for period in [1, 2, 7, 10, 1000] {
            let mut e = Every::new(period);
            for k in 1..5000 {
                assert_eq!(e.due(k), k % period == 0, "period {period}, step {k}");
            }
        }
    }

    #[test]
    fn fault_names_are_serdes() {
        for f in [WheelFault::None, WheelFault::ZeroTorque, WheelFault::Stuck] {
            assert_eq!(serde_json::to_string(&f).unwrap(), format!("\"{}\"", fault_str(f)));
        }
    }
}
