//! Helpers shared by the integration tests: finite runs, and MCAP logs read back with the
//! `mcap` crate's own readers.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use omr_sim::Run;
use serde_json::Value;

/// Every value of the run's series and metrics is finite (panics naming the first that is not).
pub fn finite_run(r: &Run) {
    let s = &r.series;
    // Sampled at the default 100 Hz, the first sample at t = 0.
    let samples = (r.metrics.steps as f64 * r.dt * 100.0).round() as usize + 1;
    assert_eq!(s.t.len(), samples, "{} {}", r.scenario, r.controller);
    let mut all = Vec::new();
    all.extend(s.t.iter().chain(&s.w_norm).chain(&s.s_norm).copied());
    for v in s.q.iter().chain(&s.q_d).chain(&s.tau).chain(&s.disturbance) {
        all.extend(v);
    }
    for t in &s.terms {
        for v in [t.network, t.feedback, t.robust, t.pd, t.model, t.s] {
            all.extend(v);
        }
        all.push(t.w_norm);
    }
    let m = &r.metrics;
    all.extend([
        m.position_rms,
        m.position_max,
        m.position_rms_after,
        m.position_max_after,
        m.heading_rms,
        m.heading_rms_after,
        m.wrench_rms,
        m.body_energy,
        m.wheel_energy,
        m.saturation_fraction,
        m.slip_fraction,
        m.final_w_norm,
        m.w_max,
        m.ultimate_s,
    ]);
    if let Some(t) = m.theorem1 {
        all.extend([t.bound, t.w_max, t.d_qmin]);
    }
    if let Some(i) = all.iter().position(|x| !x.is_finite()) {
        panic!("{} {}: value {i} is {}", r.scenario, r.controller, all[i]);
    }
}

/// A fresh directory under cargo's per-target temporary directory.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("omr-sim-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// One message read back.
#[derive(Clone, Debug)]
pub struct Msg {
    pub log_time: u64,
    pub json: Value,
}

/// A log read back: messages per topic, the schema (name, encoding, bytes) and message
/// encoding per topic, and the metadata records.
#[derive(Debug, Default)]
pub struct Log {
    pub topics: BTreeMap<String, Vec<Msg>>,
    pub schemas: BTreeMap<String, (String, String, Vec<u8>)>,
    pub encodings: BTreeMap<String, String>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// The reader stopped on an error (a truncated file read tolerantly).
    pub stopped_early: bool,
}

impl Log {
    pub fn count(&self, topic: &str) -> usize {
        self.topics.get(topic).map_or(0, |v| v.len())
    }
    pub fn get(&self, topic: &str) -> &[Msg] {
        self.topics.get(topic).map_or(&[], |v| v.as_slice())
    }
}

fn add(log: &mut Log, m: mcap::Message<'_>) {
    let topic = m.channel.topic.clone();
    if let Some(s) = &m.channel.schema {
        log.schemas.insert(topic.clone(), (s.name.clone(), s.encoding.clone(), s.data.to_vec()));
    }
    log.encodings.insert(topic.clone(), m.channel.message_encoding.clone());
    let json: Value = serde_json::from_slice(&m.data)
        .unwrap_or_else(|e| panic!("{topic}: message is not JSON ({e}): {}", String::from_utf8_lossy(&m.data)));
    log.topics.entry(topic).or_default().push(Msg { log_time: m.log_time, json });
}

/// Reads a finished log with the strict reader (magic at both ends) and its metadata.
pub fn read(path: &Path) -> Log {
    let buf = std::fs::read(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let mut log = Log::default();
    for m in mcap::MessageStream::new(&buf).expect("a complete MCAP file") {
        add(&mut log, m.expect("every message reads back"));
    }
    for rec in mcap::read::LinearReader::new(&buf).expect("linear reader") {
        if let mcap::records::Record::Metadata(md) = rec.expect("record") {
            log.metadata.push((md.name.clone(), md.metadata.clone()));
        }
    }
    log
}

/// Reads what a linear reader can of a possibly truncated log (no summary, no end magic),
/// stopping at the first record that does not read.
pub fn read_tolerant(buf: &[u8]) -> Log {
    let mut log = Log::default();
    let stream = mcap::MessageStream::new_with_options(buf, mcap::read::Options::IgnoreEndMagic.into())
        .expect("the file starts like an MCAP");
    for m in stream {
        match m {
            Ok(m) => add(&mut log, m),
            Err(_) => {
                log.stopped_early = true;
                break;
            }
        }
    }
    log
}

/// Panics on a `null` or a non-finite number anywhere in `v`.
pub fn assert_no_null(topic: &str, v: &Value) {
    match v {
        Value::Null => panic!("{topic}: null in a message"),
        Value::Number(n) => assert!(n.as_f64().is_some_and(f64::is_finite), "{topic}: non-finite number {n}"),
        Value::Array(a) => a.iter().for_each(|x| assert_no_null(topic, x)),
        Value::Object(o) => o.values().for_each(|x| assert_no_null(topic, x)),
        _ => {}
    }
}

/// `{sec, nsec}` as nanoseconds.
pub fn stamp(v: &Value) -> u64 {
    v["sec"].as_u64().expect("sec") * 1_000_000_000 + v["nsec"].as_u64().expect("nsec")
}

pub fn vec3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("array");
    assert_eq!(a.len(), 3);
    [a[0].as_f64().unwrap(), a[1].as_f64().unwrap(), a[2].as_f64().unwrap()]
}
