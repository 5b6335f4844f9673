//! What a hostile probe of the `omr-sim` binary got through (issue 13): a scenario `name` that wrote outside `--out`, outputs that replaced a FIFO or a symbolic link with a regular file, arrays truncated silently, negative numbers refused by clap as "unexpected argument", a run that Ctrl-C could not stop cleanly, and a killed run's log that only a linear reader could open. Each is refused (exit 2, naming the field or flag) or handled now.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omr-sim"))
}

fn omr_sim(args: &[&str]) -> Output {
    bin().args(args).output().expect("start omr-sim")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[track_caller]
fn fails_with(args: &[&str], code: i32, needles: &[&str]) -> String {
    let o = omr_sim(args);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{args:?}: stderr {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr does not name `{n}`: {err}");
    }
    err
}

/// Every path below `dir`, sorted.
fn tree(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.symlink_metadata().unwrap().is_dir() {
                stack.push(p.clone());
            }
            out.push(p);
        }
    }
    out.sort();
    out
}

/// The circle scenario, shortened, with `name` (TOML-escaped as given).
fn circle_named(name: &str) -> String {
    omr_sim::scenario::builtin_source("circle").unwrap().replace("name = \"circle\"", &format!("name = \"{name}\""))
}

fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

mod names {
    use super::*;

    #[test]
    fn a_name_that_is_not_a_plain_file_name_exits_2_and_writes_nothing() {
        let root = common::scratch("cli-names");
        // The scenario files live in `root/in`, the run would go to `root/box/out`: anything
        // written outside `root/box/out` shows up in `root` or `root/box`.
        let input = root.join("in");
        let boxed = root.join("box");
        std::fs::create_dir_all(&input).unwrap();
        std::fs::create_dir_all(&boxed).unwrap();
        let out = boxed.join("out");
        let abs = root.join("abs-target");
        let long = "n".repeat(65);
        let names = [
            "../x".to_string(),
            "../../x".into(),
            "..".into(),
            ".".into(),
            "a/b".into(),
            abs.display().to_string(),
            "a\\u0000b".into(),
            long,
            "a\u{2215}b".into(),
            "\u{2024}\u{2024}".into(),
            "\u{ff0e}\u{ff0e}".into(),
            ".hidden".into(),
            "".into(),
        ];
        let before_root = tree(&root);
        for (k, name) in names.iter().enumerate() {
            let file = input.join(format!("s{k}.toml"));
            let src = circle_named(name);
            std::fs::write(&file, &src).unwrap();
            let line = line_of(&src, "name = ");
            let err = fails_with(
                &["run", file.to_str().unwrap(), "--duration", "0.05", "--out", out.to_str().unwrap()],
                2,
                &["`name`", &format!("line {line}"), "A-Z a-z 0-9 . _ -"],
            );
            assert!(!err.contains("panicked"), "{err}");
            // compare refuses the same file before running anything.
            fails_with(
                &["compare", "--scenarios", file.to_str().unwrap(), "--seeds", "1", "--out", out.to_str().unwrap()],
                2,
                &["`name`"],
            );
        }
        let mut after = tree(&root);
        after.retain(|p| !p.starts_with(&input));
        let mut before = before_root;
        before.retain(|p| !p.starts_with(&input));
        assert_eq!(after, before, "nothing written anywhere (not even `--out`)");
        assert!(!abs.exists() && !root.join("x").exists() && !boxed.join("x").exists());
    }

    #[test]
    fn a_plain_name_runs_into_its_directory_below_out() {
        let root = common::scratch("cli-names-ok");
        let file = root.join("ok.toml");
        std::fs::write(&file, circle_named("my-run_1.2")).unwrap();
        let out = root.join("out");
        let o = omr_sim(&["run", file.to_str().unwrap(), "--duration", "0.05", "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(out.join("my-run_1.2").join("run.mcap").is_file());
        assert!(out.join("my-run_1.2").join("metrics.json").is_file());
    }
}

mod arrays {
    use super::*;

    #[test]
    fn an_array_too_long_exits_2_naming_field_and_line() {
        let root = common::scratch("cli-arrays");
        let base = omr_sim::scenario::builtin_source("paper-fig4").unwrap();
        for (from, to, field) in [
            ("kd = [200.0, 200.0, 100.0]", "kd = [200, 200, 100, 1, \"junk\"]", "controller.kd"),
            ("kd = [200.0, 200.0, 100.0]", "kd = [200, 200]", "controller.kd"),
            ("kd = [200.0, 200.0, 100.0]", "kd = [200, \"x\", 100]", "controller.kd"),
            ("offset = [0.1, -0.1, 0.05]", "offset = [0.1, -0.1, 0.05, 7]", "initial.offset"),
            ("bound = [3.0, 3.0, 2.0]", "bound = [3.0, 3.0, 2.0, 1.0]", "disturbances[0].kind.bound"),
        ] {
            assert!(base.contains(from));
            let src = base.replace(from, to);
            let file = root.join("a.toml");
            std::fs::write(&file, &src).unwrap();
            let line = line_of(&src, to);
            fails_with(
                &["run", file.to_str().unwrap(), "--duration", "0.05", "--out", root.join("out").to_str().unwrap()],
                2,
                &[field, &format!("line {line}")],
            );
            assert!(!root.join("out").exists());
        }
    }

    #[test]
    fn endless_step_counts_exit_2_naming_the_field() {
        let root = common::scratch("cli-bounds");
        let base = omr_sim::scenario::builtin_source("paper-fig4").unwrap();
        for (from, to, field) in [
            ("dt = 0.001", "dt = 1e-300", "`dt`"),
            // 100 s / 5e-8 s = 2e9 steps, twice the bound.
            ("dt = 0.001", "dt = 5e-8", "`dt`"),
        ] {
            let src = base.replace(from, to);
            let file = root.join("b.toml");
            std::fs::write(&file, &src).unwrap();
            let t0 = Instant::now();
            fails_with(
                &["run", file.to_str().unwrap(), "--out", root.join("out").to_str().unwrap()],
                2,
                &[field, &format!("line {}", line_of(&src, to))],
            );
            assert!(t0.elapsed() < Duration::from_secs(20), "refused up front");
        }
    }
}

mod flags {
    use super::*;

    #[test]
    fn negative_and_out_of_range_numbers_name_the_flag_and_the_range() {
        let root = common::scratch("cli-flags");
        let out = root.to_str().unwrap();
        for (args, needles) in [
            (vec!["run", "circle", "--seed", "-1"], vec!["--seed", "-1", "0 to 18446744073709551615"]),
            (vec!["run", "circle", "--seed", "18446744073709551616"], vec!["--seed", "0 to 18446744073709551615"]),
            (vec!["run", "circle", "--seed", "1.5"], vec!["--seed", "0 to"]),
            (vec!["run", "circle", "--log-rate", "-1"], vec!["--log-rate", "-1", "> 0 Hz"]),
            (vec!["run", "circle", "--log-rate", "-inf"], vec!["--log-rate", "> 0 Hz"]),
            (vec!["run", "circle", "--duration", "-1"], vec!["--duration", "positive"]),
            (vec!["run", "circle", "--duration", "-1e400"], vec!["--duration", "positive"]),
            (vec!["run", "circle", "--duration", "-inf"], vec!["--duration", "positive"]),
            (vec!["run", "circle", "--duration", "abc"], vec!["--duration", "positive"]),
            (vec!["run", "circle", "--log-rate", "-nan"], vec!["--log-rate", "> 0 Hz"]),
            (vec!["run", "circle", "--seed", "-x"], vec!["--seed", "0 to"]),
            (vec!["compare", "--seeds", "-inf"], vec!["--seeds", "1 to 1000"]),
            (vec!["compare", "--seeds", "-1"], vec!["--seeds", "-1", "1 to 1000"]),
            (vec!["compare", "--seeds", "-99999999999999999999999"], vec!["--seeds", "1 to 1000"]),
            (vec!["compare", "--seeds", "1001"], vec!["--seeds", "1 to 1000"]),
            (vec!["compare", "--duration", "-5"], vec!["--duration"]),
            (vec!["report", "--seeds", "-3"], vec!["--seeds", "1 to 1000"]),
            (vec!["report", "--ablation-seeds", "-3"], vec!["--ablation-seeds", "1 to 1000"]),
            (vec!["report", "--timing-rounds", "-3"], vec!["--timing-rounds", "1 to 1000000"]),
            (vec!["report", "--timing-rounds", "0"], vec!["--timing-rounds", "1 to 1000000"]),
            (vec!["report", "--duration", "-3"], vec!["--duration"]),
        ] {
            let mut a = args.clone();
            a.extend(["--out", out]);
            let err = fails_with(&a, 2, &needles);
            assert!(!err.contains("unexpected argument"), "{a:?}: {err}");
        }
        assert_eq!(tree(&root), Vec::<PathBuf>::new(), "nothing written");
    }
}

#[cfg(unix)]
mod outputs {
    use super::*;
    use std::os::unix::fs::{FileTypeExt, symlink};

    fn run_into(out: &Path) -> Output {
        omr_sim(&["run", "circle", "--duration", "0.05", "--controller", "pd", "--out", out.to_str().unwrap()])
    }

    #[test]
    fn a_symlinked_output_is_written_through_and_stays_a_link() {
        let root = common::scratch("cli-out-link");
        let out = root.join("out");
        let dir = out.join("circle");
        std::fs::create_dir_all(&dir).unwrap();
        let target = root.join("elsewhere.json");
        symlink(&target, dir.join("metrics.json")).unwrap();
        let o = run_into(&out);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(dir.join("metrics.json").symlink_metadata().unwrap().file_type().is_symlink());
        let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&target).unwrap()).unwrap();
        assert_eq!(m["controller"], "pd");
        // No temporary file left beside the link or the target.
        assert!(tree(&root).iter().all(|p| !p.to_string_lossy().contains(".partial-")), "{:?}", tree(&root));
    }

    #[test]
    fn a_fifo_or_a_directory_at_an_output_is_refused_without_blocking() {
        let root = common::scratch("cli-out-fifo");
        let out = root.join("out");
        let dir = out.join("circle");
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("run.mcap");
        assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
        let t0 = Instant::now();
        let mut child = bin()
            .args(["run", "circle", "--duration", "0.05", "--out"])
            .arg(&out)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Opening the FIFO for writing would block forever: the run must end on its own.
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if t0.elapsed() > Duration::from_secs(60) {
                child.kill().unwrap();
                panic!("omr-sim blocked on the FIFO");
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(2), "{err}");
        assert!(err.contains("a FIFO") && err.contains("run.mcap") && err.contains("--out"), "{err}");
        assert!(fifo.symlink_metadata().unwrap().file_type().is_fifo(), "the FIFO is still a FIFO");
        assert_eq!(tree(&out), vec![dir.clone(), fifo.clone()], "nothing else written");

        // A directory where metrics.json goes: refused, the directory kept.
        std::fs::remove_file(&fifo).unwrap();
        std::fs::create_dir(dir.join("metrics.json")).unwrap();
        let o = run_into(&out);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
        assert!(text(&o.stderr).contains("a directory"), "{}", text(&o.stderr));
        assert!(dir.join("metrics.json").is_dir());
        assert_eq!(tree(&out), vec![dir.clone(), dir.join("metrics.json")], "checked before the run: nothing written");
    }

    #[test]
    fn an_existing_regular_output_is_replaced_whole() {
        let root = common::scratch("cli-out-replace");
        let out = root.join("out");
        let dir = out.join("circle");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("run.mcap"), b"old").unwrap();
        std::fs::write(dir.join("metrics.json"), b"old").unwrap();
        // A partial file of a process that no longer runs (a PID above the kernel's maximum).
        let stale = dir.join(".run.mcap.partial-4194305");
        std::fs::write(&stale, b"left by a killed run").unwrap();
        let o = run_into(&out);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let log = common::read(&dir.join("run.mcap"));
        assert_eq!(log.count("/controller/state"), 6, "0.05 s at 100 Hz and t = 0");
        assert!(std::fs::read(dir.join("metrics.json")).unwrap().starts_with(b"{"));
        assert!(!stale.exists(), "the stale partial of a dead process is removed");
    }
}

#[cfg(unix)]
mod interrupt {
    use super::*;

    #[test]
    fn ctrl_c_stops_a_long_run_with_130_and_removes_its_partial_outputs() {
        let root = common::scratch("cli-sigint");
        let out = root.join("out");
        // An hour of simulated time: far longer than the test waits.
        let long = root.join("long.toml");
        let src = omr_sim::scenario::builtin_source("paper-fig4").unwrap();
        std::fs::write(&long, src.replace("\nduration = 100.0\n", "\nduration = 3600.0\n")).unwrap();
        let mut child = bin()
            .arg("run")
            .arg(&long)
            .args(["--log-rate", "full", "--out"])
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let partial = out.join("paper-fig4").join(format!(".run.mcap.partial-{}", child.id()));
        let t0 = Instant::now();
        while !(partial.is_file() && std::fs::metadata(&partial).unwrap().len() > 0) {
            assert!(t0.elapsed() < Duration::from_secs(60), "the run never started writing");
            assert!(child.try_wait().unwrap().is_none(), "the run ended before the signal");
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
        let t1 = Instant::now();
        let status = child.wait().unwrap();
        assert!(t1.elapsed() < Duration::from_secs(10), "stopped promptly");
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(130), "{err}");
        assert!(err.contains("interrupted"), "{err}");
        assert!(!out.join("paper-fig4").exists() || tree(&out.join("paper-fig4")).is_empty(), "{:?}", tree(&out));
        assert!(!out.join("paper-fig4").exists(), "the directory the run made is removed: {:?}", tree(&out));
    }
}

mod recover {
    use super::*;

    /// Log times of `/controller/state`, read through the summary's chunk index only (what
    /// an indexed reader does).
    fn indexed_states(buf: &[u8]) -> Vec<u64> {
        let summary = mcap::Summary::read(buf).expect("summary reads").expect("a summary");
        let mut chunks = summary.chunk_indexes.clone();
        chunks.sort_by_key(|c| c.chunk_start_offset);
        let mut out = Vec::new();
        for c in &chunks {
            for m in summary.stream_chunk(buf, c).expect("the index points at a chunk") {
                let m = m.expect("message");
                if m.channel.topic == "/controller/state" {
                    out.push(m.log_time);
                }
            }
        }
        out
    }

    #[cfg(unix)]
    #[test]
    fn a_killed_runs_partial_log_recovers_to_an_indexed_file_with_every_sample() {
        let root = common::scratch("cli-recover-killed");
        let out = root.join("out");
        let long = root.join("long.toml");
        let src = omr_sim::scenario::builtin_source("paper-fig4").unwrap();
        assert!(src.contains("\nduration = 100.0\n"));
        std::fs::write(&long, src.replace("\nduration = 100.0\n", "\nduration = 3600.0\n")).unwrap();
        let mut child = bin()
            .arg("run")
            .arg(&long)
            .args(["--controller", "pd", "--out"])
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let partial = out.join("paper-fig4").join(format!(".run.mcap.partial-{}", child.id()));
        // At least 2 simulated seconds on disk, then SIGKILL (no handler runs).
        let t0 = Instant::now();
        loop {
            let seen =
                std::fs::read(&partial).map(|b| common::read_tolerant(&b).count("/controller/state")).unwrap_or(0);
            if seen >= 201 {
                break;
            }
            assert!(t0.elapsed() < Duration::from_secs(120), "the run never wrote 2 s");
            std::thread::sleep(Duration::from_millis(50));
        }
        child.kill().unwrap();
        child.wait().unwrap();
        let cut = std::fs::read(&partial).unwrap();
        assert!(!matches!(mcap::Summary::read(&cut), Ok(Some(_))), "a killed log has no summary");
        let linear = common::read_tolerant(&cut);
        let fixed = root.join("recovered.mcap");
        let o = omr_sim(&["recover", partial.to_str().unwrap(), fixed.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let states = indexed_states(&std::fs::read(&fixed).unwrap());
        assert_eq!(states.len(), linear.count("/controller/state"), "every sample the cut file holds");
        assert!(states.len() >= 201);
        for (k, t) in states.iter().enumerate() {
            assert_eq!(*t, k as u64 * 10_000_000, "sample {k}: from t = 0, 10 ms apart, no gap");
        }
        // The run's metadata (scenario, controller, seed) survives.
        assert!(!common::read(&fixed).metadata.is_empty());
    }

    #[test]
    fn recover_writes_an_indexed_log_of_a_cut_one_and_refuses_what_is_not_mcap() {
        let root = common::scratch("cli-recover");
        let out = root.join("out");
        let o = omr_sim(&["run", "circle", "--duration", "3.5", "--controller", "pd", "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let whole = std::fs::read(out.join("circle/run.mcap")).unwrap();
        let cut = root.join("cut.mcap");
        std::fs::write(&cut, &whole[..whole.len() * 2 / 3]).unwrap();
        let fixed = root.join("fixed.mcap");
        let o = omr_sim(&["recover", cut.to_str().unwrap(), fixed.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(text(&o.stdout).contains("cut short"), "{}", text(&o.stdout));
        let buf = std::fs::read(&fixed).unwrap();
        let summary = mcap::Summary::read(&buf).unwrap().expect("a summary");
        assert!(!summary.chunk_indexes.is_empty());
        // Every sample the cut file holds (what a linear reader finds in it), from t = 0,
        // 10 ms apart, now through the index.
        let linear = common::read_tolerant(&whole[..whole.len() * 2 / 3]);
        let states = indexed_states(&buf);
        assert_eq!(states.len(), linear.count("/controller/state"));
        assert!(states.len() > 100 && states.len() < 351, "{} samples of 351", states.len());
        for (k, t) in states.iter().enumerate() {
            assert_eq!(*t, k as u64 * 10_000_000, "sample {k}");
        }

        let junk = root.join("junk.bin");
        std::fs::write(&junk, b"not an mcap file").unwrap();
        fails_with(&["recover", junk.to_str().unwrap(), root.join("j.mcap").to_str().unwrap()], 2, &["`IN`", "MCAP"]);
        assert!(!root.join("j.mcap").exists());
        fails_with(&["recover", root.join("none").to_str().unwrap(), fixed.to_str().unwrap()], 2, &["`IN`", "none"]);
    }
}
