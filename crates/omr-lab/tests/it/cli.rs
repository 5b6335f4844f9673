//! The `omr-sim` binary end to end: `run` (files written, table printed, metrics equal to
//! the library's run), `compare` (CSV and JSON, mean and spread recomputed here from the
//! library's runs), `list`, `show`; exit code 2 with a message naming the scenario, the
//! file, the field or the option for bad input, and 1 for a failure while running.

use crate::common;

use std::path::Path;
use std::process::{Command, Output};

use omr_sim::{BUILTIN, RunOptions, Scenario, run};

fn omr_sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omr-sim")).args(args).output().expect("start omr-sim")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[track_caller]
fn fails_with(args: &[&str], code: i32, needles: &[&str]) {
    let o = omr_sim(args);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{args:?}: stderr {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr does not name `{n}`: {err}");
    }
}

#[test]
fn list_names_every_builtin_and_show_prints_its_toml() {
    let o = omr_sim(&["list"]);
    assert!(o.status.success());
    let out = text(&o.stdout);
    for name in BUILTIN {
        assert!(out.contains(&format!("| {name} |")), "{name} missing from\n{out}");
    }
    let file =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../omr-sim/scenarios/paper-fig4.toml"))
            .unwrap();
    let o = omr_sim(&["show", "paper-fig4"]);
    assert!(o.status.success());
    assert_eq!(text(&o.stdout), file);
    fails_with(&["show", "no-such-scenario"], 2, &["no-such-scenario"]);
}

#[test]
fn run_writes_the_log_plots_and_metrics_and_prints_the_table() {
    let dir = common::scratch("cli-run");
    let out = dir.to_str().unwrap();
    let o = omr_sim(&["run", "paper-fig4", "--duration", "1.5", "--seed", "7", "--out", out, "--controller", "pd"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    let run_dir = dir.join("paper-fig4");
    for f in ["run.mcap", "path.png", "errors.png", "wrench.png", "network.png", "metrics.json"] {
        let p = run_dir.join(f);
        assert!(p.is_file() && std::fs::metadata(&p).unwrap().len() > 100, "{} missing or empty", p.display());
        assert!(stdout.contains(&p.display().to_string()), "the output does not list {f}");
    }
    // The numbers are the library's run with the same options.
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let lib = run(&sc, "pd", &RunOptions { seed: Some(7), duration: Some(1.5), ..RunOptions::default() }).unwrap();
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(run_dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["seed"], 7);
    assert_eq!(m["controller"], "pd");
    assert_eq!(m["metrics"]["position_rms"].as_f64().unwrap(), lib.metrics.position_rms);
    assert_eq!(m["metrics"]["steps"].as_u64().unwrap(), 1500);
    assert!(stdout.contains(&format!("| position RMS | {:.3} mm |", lib.metrics.position_rms * 1e3)), "{stdout}");
    // The log holds 1.5 s at 100 Hz.
    let log = common::read(&run_dir.join("run.mcap"));
    assert_eq!(log.count("/controller/state"), 151);

    // A scenario file works the same, and full rate logs every step.
    let file = dir.join("mine.toml");
    std::fs::write(
        &file,
        omr_sim::scenario::builtin_source("circle").unwrap().replace("name = \"circle\"", "name = \"mine\""),
    )
    .unwrap();
    let o = omr_sim(&["run", file.to_str().unwrap(), "--duration", "0.2", "--out", out, "--log-rate", "full"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(common::read(&dir.join("mine/run.mcap")).count("/controller/state"), 201);
}

#[test]
fn bad_input_exits_2_naming_it_and_failures_exit_1() {
    let dir = common::scratch("cli-bad");
    let out = dir.to_str().unwrap();
    fails_with(&["run", "no-such-scenario", "--out", out], 2, &["no-such-scenario"]);
    let missing = dir.join("missing.toml");
    fails_with(&["run", missing.to_str().unwrap(), "--out", out], 2, &[missing.to_str().unwrap()]);
    // A typo in a field: named, with its line.
    let bad = dir.join("bad.toml");
    let src = omr_sim::scenario::builtin_source("paper-fig4").unwrap().replace("duration = 100.0", "duraton = 100.0");
    std::fs::write(&bad, src).unwrap();
    fails_with(&["run", bad.to_str().unwrap(), "--out", out], 2, &["duraton", "line 5", "bad.toml"]);
    // A value out of its domain: named.
    let src = omr_sim::scenario::builtin_source("paper-fig4").unwrap().replace("dt = 0.001", "dt = -0.001");
    std::fs::write(&bad, src).unwrap();
    fails_with(&["run", bad.to_str().unwrap(), "--out", out], 2, &["`dt`"]);
    fails_with(&["run", "paper-fig4", "--controller", "nope", "--out", out], 2, &["nope"]);
    fails_with(&["run", "paper-fig4", "--duration", "-1", "--out", out], 2, &["duration"]);
    fails_with(&["run", "paper-fig4", "--log-rate", "fast", "--out", out], 2, &["fast"]);
    fails_with(&["run"], 2, &["SCENARIO"]);
    fails_with(&["frobnicate"], 2, &["frobnicate"]);
    fails_with(&["compare", "--scenarios", "paper-fig4,nope", "--out", out], 2, &["nope"]);
    fails_with(&["compare", "--controllers", "pd,xx", "--out", out], 2, &["xx"]);
    fails_with(&["compare", "--seeds", "0", "--out", out], 2, &["seeds"]);
    assert_eq!(std::fs::read_dir(&dir).unwrap().filter(|e| e.as_ref().unwrap().path().is_dir()).count(), 0);
    // The output directory cannot be made (a file is in the way): a failure while running.
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").unwrap();
    let inside = blocker.join("sub");
    fails_with(
        &["run", "circle", "--duration", "0.1", "--out", inside.to_str().unwrap()],
        1,
        &[inside.to_str().unwrap()],
    );
}

#[test]
fn compare_prints_mean_and_spread_and_writes_csv_and_json() {
    let dir = common::scratch("cli-compare");
    let o = omr_sim(&[
        "compare",
        "--scenarios",
        "paper-fig4,circle",
        "--controllers",
        "pd,ct",
        "--seeds",
        "3",
        "--duration",
        "0.5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("12 runs"), "{stdout}");
    let csv = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 4, "{csv}");
    assert!(
        lines[0].starts_with("scenario,controller,runs,position_rms_mean,position_rms_sd,position_rms_after_mean,")
    );
    assert_eq!(std::fs::read_to_string(dir.join("compare-runs.csv")).unwrap().lines().count(), 1 + 12);
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("compare.json")).unwrap()).unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 12);
    // Mean and sample standard deviation over the scenario's seed and the next two,
    // recomputed here from the library's runs.
    for (name, c) in [("paper-fig4", "pd"), ("circle", "ct")] {
        let sc = Scenario::builtin(name).unwrap();
        let v: Vec<f64> = (0..3)
            .map(|i| {
                let opts = RunOptions { seed: Some(sc.seed + i), duration: Some(0.5), ..RunOptions::default() };
                run(&sc, c, &opts).unwrap().metrics.position_rms_after
            })
            .collect();
        let mean = (v[0] + v[1] + v[2]) / 3.0;
        let sd = (((v[0] - mean).powi(2) + (v[1] - mean).powi(2) + (v[2] - mean).powi(2)) / 2.0).sqrt();
        let row = lines.iter().find(|l| l.starts_with(&format!("{name},{c},3,"))).expect("row");
        let cells: Vec<f64> = row.split(',').skip(5).map(|x| x.parse().unwrap()).collect();
        assert!((cells[0] - mean).abs() <= 1e-12 * mean.abs(), "{name}/{c}: mean {} vs {mean}", cells[0]);
        assert!((cells[1] - sd).abs() <= 1e-9 * (sd + 1e-300), "{name}/{c}: sd {} vs {sd}", cells[1]);
        assert!(sd > 0.0, "seeds differ, so the spread is not 0");
        assert!(stdout.contains(&format!(" | {:.4} ± {:.4} | ", mean * 1e3, sd * 1e3)), "{stdout}");
    }
}

/// `--set KEY=VALUE` on `run`, `show` and `compare`: the run is the library's run of the
/// changed scenario written out by hand, `show` prints the merged scenario, and a bad key
/// exits 2 naming it and the keys it could have been.
#[test]
fn set_changes_one_value_of_run_show_and_compare() {
    let dir = common::scratch("cli-set");
    let out = dir.to_str().unwrap();
    let sets = ["--set", "robot.ground.rolling_coulomb=0", "--set", "controller.kd=[300,300,150]"];
    // The same change written out by hand, through the library.
    let by_hand = Scenario::from_toml(
        &omr_sim::scenario::builtin_source("paper-fig4")
            .unwrap()
            .replace("robot = \"walker\"", "robot = { preset = \"walker\", ground = { rolling_coulomb = 0.0 } }")
            .replace("kd = [200.0, 200.0, 100.0]", "kd = [300.0, 300.0, 150.0]"),
    )
    .unwrap();
    assert_ne!(by_hand, Scenario::builtin("paper-fig4").unwrap());

    let o =
        omr_sim(&[&["run", "paper-fig4", "--duration", "1", "--controller", "ct", "--out", out][..], &sets].concat());
    assert!(o.status.success(), "{}", text(&o.stderr));
    let lib = run(&by_hand, "ct", &RunOptions { duration: Some(1.0), ..RunOptions::default() }).unwrap();
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("paper-fig4/metrics.json")).unwrap()).unwrap();
    assert_eq!(m["metrics"]["position_rms"].as_f64().unwrap(), lib.metrics.position_rms);

    let o = omr_sim(&[&["show", "paper-fig4"][..], &sets].concat());
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(Scenario::from_toml(&text(&o.stdout)).unwrap(), by_hand, "{}", text(&o.stdout));

    let o = omr_sim(
        &[
            &[
                "compare",
                "--scenarios",
                "paper-fig4",
                "--controllers",
                "ct",
                "--seeds",
                "1",
                "--duration",
                "1",
                "--out",
                out,
            ][..],
            &sets,
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("compare.json")).unwrap()).unwrap();
    assert_eq!(json["runs"][0]["metrics"]["position_rms"].as_f64().unwrap(), lib.metrics.position_rms);

    fails_with(
        &["run", "paper-fig4", "--set", "robot.ground.rolling_colomb=0", "--out", out],
        2,
        &["--set robot.ground.rolling_colomb", "`rolling_coulomb`", "`mu`", "did you mean"],
    );
    fails_with(&["show", "paper-fig4", "--set", "controller.kdd=1"], 2, &["controller.kdd", "`kd`"]);
    fails_with(&["compare", "--set", "durration=1", "--out", out], 2, &["durration", "`duration`"]);
    fails_with(&["run", "paper-fig4", "--set", "nokey", "--out", out], 2, &["--set", "nokey", "key=value"]);
    assert!(!dir.join("paper-fig4/run.mcap.partial").exists());
}
