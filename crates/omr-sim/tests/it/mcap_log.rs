//! The MCAP log read back with the `mcap` crate: every channel with its count, every message
//! valid against its schema, times monotonic, no null, the metadata, the values equal to an
//! unlogged run's, events in `/log`, full rate, non-finite values, walls, floor patches and
//! stuck wheels in the messages, and refused options.

use crate::common;

use common::{Log, assert_no_null, read, scratch, stamp, vec3};
use omr_sim::logging::{LogOptions, McapLogger, TOPICS, run_scenario};
use omr_sim::{
    Command, Controller, Measurement, ReferenceSample, RunError, RunOptions, Scenario, run, run_observed,
    run_observed_with,
};
use serde_json::Value;

/// Logged numbers carry 9 significant digits: equal to the run's within 5e-9 relative.
#[track_caller]
fn close(logged: f64, exact: f64, what: &str) {
    assert!((logged - exact).abs() <= 5e-9 * exact.abs() + 1e-300, "{what}: logged {logged} vs {exact}");
}

#[track_caller]
fn close3(logged: [f64; 3], exact: [f64; 3], what: &str) {
    for a in 0..3 {
        close(logged[a], exact[a], what);
    }
}

fn schema_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas")
}

/// Every message valid against the schema embedded in the file, and that schema is the
/// repository's file whose `title` is the schema name.
fn check_schemas(log: &Log) {
    for (topic, schema_name) in TOPICS {
        let (name, encoding, data) = log.schemas.get(topic).unwrap_or_else(|| panic!("{topic} has no messages"));
        assert_eq!(name, schema_name, "{topic}");
        assert_eq!(encoding, "jsonschema", "{topic}");
        assert_eq!(log.encodings[topic], "json", "{topic}");
        let file = std::fs::read(schema_dir().join(format!("{name}.json"))).expect("schema file in the repo");
        assert_eq!(data, &file, "{topic}: embedded schema differs from schemas/{name}.json");
        let schema: Value = serde_json::from_slice(data).unwrap();
        assert_eq!(schema["title"], Value::String(name.clone()), "schema name = the file's title");
        let validator = jsonschema::validator_for(&schema).unwrap_or_else(|e| panic!("{name}: bad schema: {e}"));
        for m in log.get(topic) {
            if let Err(e) = validator.validate(&m.json) {
                panic!("{topic}: message invalid against {name}: {e}\n{}", m.json);
            }
            assert_no_null(topic, &m.json);
        }
        // Log times never go back on a channel.
        for w in log.get(topic).windows(2) {
            assert!(w[1].log_time >= w[0].log_time, "{topic}: log time goes back");
        }
    }
}

#[test]
fn foxglove_schemas_are_the_upstream_files() {
    // The copies in the repo are Foxglove's files unchanged (when the project's shared/ is beside the clone).
    let shared = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/foxglove-schemas");
    if !shared.is_dir() {
        eprintln!("{} not present: skipping the upstream comparison", shared.display());
        return;
    }
    for (_, name) in TOPICS.iter().filter(|(_, n)| n.starts_with("foxglove.")) {
        let ours = std::fs::read(schema_dir().join(format!("{name}.json"))).unwrap();
        let upstream = std::fs::read(shared.join(format!("{}.json", name.trim_start_matches("foxglove.")))).unwrap();
        assert_eq!(ours, upstream, "{name}");
    }
}

#[test]
fn every_channel_reads_back_with_its_count_and_schema_and_the_run_is_unchanged() {
    let dir = scratch("log");
    let path = dir.join("run.mcap");
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let opts = RunOptions { duration: Some(3.0), ..RunOptions::default() };
    let logged = run_scenario(&sc, "rbf", &opts, Some(&path)).unwrap();
    let plain = run(&sc, "rbf", &opts).unwrap();
    assert_eq!(logged, plain, "logging changed the run");

    let log = read(&path);
    check_schemas(&log);
    // 3 s at 100 Hz, the first tick at t = 0: 301 ticks.
    let ticks = 301;
    for topic in ["/robot/pose", "/reference/pose", "/controller/state", "/wheels", "/disturbance"] {
        assert_eq!(log.count(topic), ticks, "{topic}");
    }
    assert_eq!(log.count("/tf"), 2 * ticks);
    // At t = 0 and at every simulated second.
    assert_eq!(log.count("/robot/path"), 4);
    assert_eq!(log.count("/scene"), 4);
    // At t = 0 (then every 10 s).
    assert_eq!(log.count("/reference/path"), 1);
    let logs: Vec<&str> = log.get("/log").iter().map(|m| m.json["message"].as_str().unwrap()).collect();
    assert!(logs.first().unwrap().starts_with("run started"), "{logs:?}");
    assert!(logs.last().unwrap().starts_with("run finished"), "{logs:?}");

    // The logged samples are the unlogged run's series (same instants, same values), and
    // the message times are the simulated times.
    let states = log.get("/controller/state");
    assert_eq!(states.len(), plain.series.t.len());
    for (k, m) in states.iter().enumerate() {
        let t = plain.series.t[k];
        assert_eq!(m.log_time, (t * 1e9).round() as u64);
        assert_eq!(stamp(&m.json["timestamp"]), m.log_time);
        let q = vec3(&m.json["q"]);
        let q_d = vec3(&m.json["q_d"]);
        close3(q, plain.series.q[k], "q");
        close3(q_d, plain.series.q_d[k], "q_d");
        close3(vec3(&m.json["tau"]), plain.series.tau[k], "tau");
        close(m.json["w_norm"].as_f64().unwrap(), plain.series.w_norm[k], "w_norm");
        assert_eq!(m.json["t"].as_f64().unwrap(), t, "the time is exact");
        // e = q_d - q with the heading wrapped, recomputed here from the unlogged run's
        // exact poses (the log rounds e itself, not the difference of rounded poses).
        let e = vec3(&m.json["e"]);
        let (q, q_d) = (plain.series.q[k], plain.series.q_d[k]);
        let mut h = q_d[2] - q[2];
        while h > std::f64::consts::PI {
            h -= 2.0 * std::f64::consts::PI;
        }
        while h <= -std::f64::consts::PI {
            h += 2.0 * std::f64::consts::PI;
        }
        close(e[0], q_d[0] - q[0], "e_x");
        close(e[1], q_d[1] - q[1], "e_y");
        assert!((e[2] - h).abs() <= 5e-9 * h.abs() + 1e-15, "e_phi {} vs {h}", e[2]);
        // The terms add up to the wrench (rbf: network + feedback + robust + PD).
        let terms = ["network", "feedback", "robust", "pd", "model"];
        for a in 0..3 {
            let sum: f64 = terms.iter().map(|n| vec3(&m.json[*n])[a]).sum();
            let size: f64 = terms.iter().map(|n| vec3(&m.json[*n])[a].abs()).sum();
            assert!((sum - plain.series.tau[k][a]).abs() <= 1e-8 * size + 1e-12, "terms at {t}");
        }
    }
    // At most 9 significant digits in the numbers written (the file stays small).
    let raw = String::from_utf8(serde_json::to_vec(&states[states.len() / 2].json).unwrap()).unwrap();
    for num in
        raw.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-')).filter(|w| w.contains('.'))
    {
        let mantissa = num.split('e').next().unwrap();
        let digits = mantissa
            .trim_start_matches('-')
            .trim_start_matches(['0', '.'])
            .chars()
            .filter(char::is_ascii_digit)
            .count();
        assert!(digits <= 9, "{num} has {digits} significant digits");
    }
    // /tf: world -> base_link is the pose, the quaternion a rotation about z by the heading.
    let tf: Vec<&Value> = log.get("/tf").iter().map(|m| &m.json).collect();
    for (k, pair) in tf.chunks(2).enumerate() {
        assert_eq!(pair[0]["child_frame_id"], "base_link");
        assert_eq!(pair[1]["child_frame_id"], "reference");
        let q = plain.series.q[k];
        let tr = &pair[0]["translation"];
        close(tr["x"].as_f64().unwrap(), q[0], "tf x");
        close(tr["y"].as_f64().unwrap(), q[1], "tf y");
        let r = &pair[0]["rotation"];
        let (z, w) = (r["z"].as_f64().unwrap(), r["w"].as_f64().unwrap());
        let yaw = 2.0 * z.atan2(w);
        assert!((yaw.sin() - q[2].sin()).abs() < 1e-8 && (yaw.cos() - q[2].cos()).abs() < 1e-8);
        assert!((z * z + w * w - 1.0).abs() < 1e-8);
    }
    // /disturbance is the series' disturbance; the wheels are the robot's four.
    for (k, m) in log.get("/disturbance").iter().enumerate() {
        close3(vec3(&m.json["wrench"]), plain.series.disturbance[k], "disturbance");
    }
    for m in log.get("/wheels") {
        assert_eq!(m.json["wheels"].as_array().unwrap().len(), 4);
    }
    // The scene: the robot entity is frame-locked to base_link, footprint + 4 wheels (+ nose).
    let scene = &log.get("/scene")[0].json["entities"][0];
    assert_eq!(scene["frame_id"], "base_link");
    assert_eq!(scene["frame_locked"], true);
    let robot = sc.robot();
    let cubes = scene["cubes"].as_array().unwrap();
    assert_eq!(cubes.len(), 1 + 4 + 1);
    close(cubes[0]["size"]["x"].as_f64().unwrap(), 2.0 * robot.footprint[0], "footprint");
    close(cubes[0]["size"]["y"].as_f64().unwrap(), 2.0 * robot.footprint[1], "footprint");
    // The reference path is the reference, every 0.1 s over the run.
    let path = log.get("/reference/path")[0].json["poses"].as_array().unwrap().clone();
    assert_eq!(path.len(), 31);
    for (i, p) in path.iter().enumerate() {
        let q = sc.reference.at(i as f64 * 0.1).q;
        close(p["position"]["x"].as_f64().unwrap(), q[0], "path x");
        close(p["position"]["y"].as_f64().unwrap(), q[1], "path y");
    }

    // The metadata record: the scenario round-trips, the controller and seed are named.
    let (name, md) = log.metadata.first().expect("a metadata record");
    assert_eq!(name, "omr-sim");
    assert_eq!(md["controller"], "rbf");
    assert_eq!(md["seed"], sc.seed.to_string());
    assert_eq!(md["log_rate"], "100");
    assert_eq!(Scenario::from_toml(&md["scenario_toml"]).unwrap(), sc);
    let overrides: Value = serde_json::from_str(&md["controller_overrides"]).unwrap();
    assert_eq!(overrides["kd"], serde_json::json!([200.0, 200.0, 100.0]));
}

#[test]
fn events_are_logged_when_they_happen_and_full_rate_logs_every_step() {
    let dir = scratch("events");
    let text = format!(
        "{}\n[[events]]\nat = 0.25\naction = {{ type = \"wheel-fault\", wheel = 1, fault = \"zero-torque\" }}\n",
        omr_sim::scenario::builtin_source("paper-fig4").unwrap()
    );
    let sc = Scenario::from_toml(&text).unwrap();
    let path = dir.join("full.mcap");
    let mut logger = McapLogger::create(&path, &LogOptions { rate: 0.0, ..LogOptions::default() }).unwrap();
    let opts = RunOptions { duration: Some(0.5), ..RunOptions::default() };
    run_observed(&sc, "pd", &opts, &mut logger).unwrap();
    let log = read(&path);
    check_schemas(&log);
    assert_eq!(log.count("/controller/state"), 501, "every physics step of 0.5 s at 1 ms, and t = 0");
    assert_eq!(log.count("/tf"), 2 * 501);
    let ev: Vec<&common::Msg> =
        log.get("/log").iter().filter(|m| m.json["message"].as_str().unwrap().starts_with("event at")).collect();
    assert_eq!(ev.len(), 1);
    assert!(ev[0].json["message"].as_str().unwrap().contains("wheel 1 fault zero-torque"));
    // Applied before the step starting at 0.25 s: seen after it, at 0.251 s.
    assert_eq!(ev[0].log_time, 251_000_000);
    // From then on the wheel reports its fault.
    for m in log.get("/wheels") {
        let f = m.json["wheels"][1]["fault"].as_str().unwrap();
        assert_eq!(f == "zero-torque", m.log_time >= 251_000_000, "at {} ns", m.log_time);
    }
    let (_, md) = &log.metadata[0];
    assert_eq!(md["log_rate"], "1000");
}

/// A controller whose logged terms are not finite (its wrench is): what a buggy or
/// diverging controller would hand the logger.
#[derive(Debug)]
struct NonFiniteTerms;

impl Controller for NonFiniteTerms {
    fn name(&self) -> &'static str {
        "non-finite-terms"
    }
    fn reset(&mut self) {}
    fn step(&mut self, _: &Measurement, _: &ReferenceSample, _: f64) -> Command {
        let mut c = Command::default();
        c.terms.network = [f64::INFINITY, f64::NEG_INFINITY, 1.5];
        c.terms.robust = [f64::NAN, 0.25, 0.0];
        c.terms.w_norm = f64::NAN;
        c
    }
}

#[test]
fn non_finite_terms_walls_floor_patches_and_stuck_wheels_are_valid_json() {
    let dir = scratch("nonfinite");
    let text = format!(
        "{}\n[[walls]]\ncenter = [3.0, 0.5]\nhalf_extents = [0.1, 1.0]\nangle = 0.3\n\
         [[events]]\nat = 0.1\naction = {{ type = \"floor-patch\", region = {{ min = [0.0, -1.0], max = [1.0, 1.0], mu_scale = 0.5 }} }}\n\
         [[events]]\nat = 0.2\naction = {{ type = \"wheel-fault\", wheel = 2, fault = \"stuck\" }}\n",
        omr_sim::scenario::builtin_source("paper-fig4").unwrap()
    );
    let sc = Scenario::from_toml(&text).unwrap();
    let path = dir.join("run.mcap");
    let mut logger = McapLogger::create(&path, &LogOptions::default()).unwrap();
    let opts = RunOptions { duration: Some(1.5), ..RunOptions::default() };
    run_observed_with(&sc, &mut NonFiniteTerms, &opts, &mut logger).unwrap();
    let log = read(&path);
    // Every message valid, no null anywhere.
    check_schemas(&log);
    assert_eq!(log.count("/controller/state"), 151);
    for m in log.get("/controller/state") {
        if m.log_time == 0 {
            continue; // before the first control step: zero terms
        }
        // The documented substitutes: +-f64::MAX for infinities, 0 for NaN; finite ones as they are.
        assert_eq!(vec3(&m.json["network"]), [f64::MAX, -f64::MAX, 1.5], "at {} ns", m.log_time);
        assert_eq!(vec3(&m.json["robust"]), [0.0, 0.25, 0.0]);
        assert_eq!(m.json["w_norm"].as_f64(), Some(0.0));
    }
    let warnings = log
        .get("/log")
        .iter()
        .filter(|m| m.json["message"].as_str().unwrap().starts_with("non-finite value written"))
        .collect::<Vec<_>>();
    assert_eq!(warnings.len(), 1, "one warning per run");
    assert_eq!(warnings[0].log_time, 10_000_000, "at the first log tick after the first control step");
    // The stuck wheel from the step after 0.2 s on, by the name the schema lists.
    for m in log.get("/wheels") {
        let f = m.json["wheels"][2]["fault"].as_str().unwrap();
        assert_eq!(f == "stuck", m.log_time >= 210_000_000, "at {} ns: {f}", m.log_time);
    }
    // The scene at every flush, stamped with its own time: the robot frame-locked to
    // base_link (footprint, four wheels, nose) and the world with the wall and the patch.
    let scenes = log.get("/scene");
    assert_eq!(scenes.len(), 2, "t = 0 and the flush at 1 s");
    for m in scenes {
        let entities = m.json["entities"].as_array().unwrap();
        assert_eq!(entities.len(), 2);
        for e in entities {
            assert_eq!(stamp(&e["timestamp"]), m.log_time, "entity time = message time");
        }
        let (robot, world) = (&entities[0], &entities[1]);
        assert_eq!((robot["frame_id"].as_str(), robot["frame_locked"].as_bool()), (Some("base_link"), Some(true)));
        assert_eq!(robot["cubes"].as_array().unwrap().len(), 6);
        let world_cubes = world["cubes"].as_array().unwrap();
        let size = |c: &Value| [c["size"]["x"].as_f64().unwrap(), c["size"]["y"].as_f64().unwrap()];
        assert!(world_cubes.iter().any(|c| size(c) == [0.2, 2.0]), "the wall");
        assert!(world_cubes.iter().any(|c| size(c) == [1.0, 2.0]), "the floor patch");
        let wall = world_cubes.iter().find(|c| size(c) == [0.2, 2.0]).unwrap();
        let (z, w) =
            (wall["pose"]["orientation"]["z"].as_f64().unwrap(), wall["pose"]["orientation"]["w"].as_f64().unwrap());
        close(z, 0.15f64.sin(), "wall quaternion z");
        close(w, 0.15f64.cos(), "wall quaternion w");
    }
}

#[test]
fn bad_log_options_and_paths_are_refused_naming_them() {
    let dir = scratch("bad");
    let path = dir.join("x.mcap");
    for (opts, field) in [
        (LogOptions { rate: f64::NAN, ..LogOptions::default() }, "log_rate"),
        (LogOptions { rate: -1.0, ..LogOptions::default() }, "log_rate"),
        (LogOptions { flush_every: 2.0, ..LogOptions::default() }, "flush_every"),
        (LogOptions { flush_every: 0.0, ..LogOptions::default() }, "flush_every"),
        (LogOptions { compression_level: 0, ..LogOptions::default() }, "compression_level"),
    ] {
        let err = McapLogger::create(&path, &opts).unwrap_err();
        assert!(err.to_string().contains(field), "{err}");
        assert!(!path.exists(), "a refused option must not create the file");
    }
    let missing = dir.join("no/such/dir/run.mcap");
    let err = McapLogger::create(&missing, &LogOptions::default()).unwrap_err();
    assert!(matches!(err, RunError::Output { .. }), "{err:?}");
    assert!(err.to_string().contains("no/such/dir/run.mcap"), "{err}");
    // A bad scenario option is refused before anything is written.
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let opts = RunOptions { duration: Some(-1.0), ..RunOptions::default() };
    let log = dir.join("neg.mcap");
    let err = run_scenario(&sc, "rbf", &opts, Some(&log)).unwrap_err();
    assert!(err.to_string().contains("duration"), "{err}");
}
