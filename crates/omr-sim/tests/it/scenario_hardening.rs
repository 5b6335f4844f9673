//! Scenario files that were accepted and then misbehaved (issue 13): a `name` such as `../x` that took the run's outputs out of `--out`, fixed-length arrays written too long (`kd = [200, 200, 100, 1, "junk"]`, read as the first three) and `dt = 1e-300`, which ran forever. Each is refused at parse now, naming the field and its line.

use omr_sim::scenario::{MAX_NAME_LEN, MAX_STEPS, check_name};
use omr_sim::{BUILTIN, Robot, Scenario, ScenarioError};

/// A small valid scenario; `extra` is appended (top-level keys first, then tables).
fn scenario(top: &str, extra: &str) -> String {
    format!(
        "name = \"t\"\nrobot = \"walker\"\nduration = 1.0\ndt = 0.001\n\
         reference = {{ type = \"circle\", radius = 1.0, period = 40.0 }}\n{top}{extra}"
    )
}

/// 1-based line of the first occurrence of `needle` in `text` (computed from the text, not
/// by the parser under test).
fn line_of(text: &str, needle: &str) -> usize {
    let at = text.find(needle).unwrap_or_else(|| panic!("`{needle}` not in the text"));
    text[..at].matches('\n').count() + 1
}

#[track_caller]
fn refused(text: &str, field: &str, line: usize) -> ScenarioError {
    let e = Scenario::from_toml(text).expect_err(&format!("accepted:\n{text}"));
    let msg = e.to_string();
    assert!(msg.contains(field), "`{field}` not named in: {msg}\n{text}");
    assert_eq!(e.line(), Some(line), "line of `{field}` in: {msg}\n{text}");
    assert!(msg.starts_with(&format!("line {line}")), "{msg}");
    e
}

mod names {
    use super::*;

    #[test]
    fn only_plain_file_names_are_accepted() {
        let long = "a".repeat(MAX_NAME_LEN + 1);
        let bad = [
            "../x",
            "..",
            ".",
            "a/b",
            "a\\\\b",
            "/tmp/omr-abs",
            "",
            ".hidden",
            "a\\u0000b",
            "a b",
            "x\\ny",
            long.as_str(),
            // Unicode lookalikes of `/`, `.` and letters: not in the allowed set.
            "a\u{2215}b",
            "\u{2024}\u{2024}",
            "\u{ff58}",
            "caf\u{e9}",
        ];
        for name in bad {
            let text = scenario("", "").replace("name = \"t\"", &format!("name = \"{name}\""));
            let e = refused(&text, "`name`", 1);
            assert_eq!(e.field(), Some("name"), "{e}");
            assert!(e.to_string().contains("A-Z a-z 0-9 . _ -"), "the rule is stated: {e}");
        }
        // The accepted set, and exactly the length limit.
        for name in ["run-1", "a.b_c", "Z9", "-x", &"b".repeat(MAX_NAME_LEN)] {
            let text = scenario("", "").replace("name = \"t\"", &format!("name = \"{name}\""));
            assert!(Scenario::from_toml(&text).is_ok(), "`{name}` refused");
        }
        for name in BUILTIN {
            assert!(check_name(name).is_ok(), "built-in `{name}`");
        }
    }

    #[test]
    fn a_program_that_edits_the_name_is_refused_by_validate_and_run() {
        let mut sc = Scenario::builtin("circle").unwrap();
        sc.name = "../escape".into();
        let e = sc.validate().unwrap_err();
        assert_eq!(e.field(), Some("name"));
        let opts = omr_sim::RunOptions { duration: Some(0.01), ..Default::default() };
        let e = omr_sim::run(&sc, "pd", &opts).unwrap_err();
        assert!(e.to_string().contains("`name`"), "{e}");
    }
}

mod arrays {
    use super::*;

    /// Every fixed-length array of the schema: (where it goes, the marker replaced by the
    /// array, the field path, its length).
    fn fields() -> Vec<(String, &'static str, usize)> {
        let mut v: Vec<(String, &'static str, usize)> = Vec::new();
        for (f, n) in [
            ("kd", 3),
            ("lam", 3),
            ("gamma", 3),
            ("pd_kp", 3),
            ("pd_kv", 3),
            ("velocity_scale", 3),
            ("acceleration_scale", 3),
            ("input_scale", 12),
        ] {
            v.push((scenario(&format!("controller = {{ {f} = @ }}\n"), ""), leak(format!("controller.{f}")), n));
        }
        v.push((scenario("initial = { offset = @ }\n", ""), "initial.offset", 3));
        v.push((scenario("initial = { velocity = @ }\n", ""), "initial.velocity", 3));
        v.push((scenario("sensors = { pose_noise = @ }\n", ""), "sensors.pose_noise", 3));
        v.push((scenario("sensors = { velocity_noise = @ }\n", ""), "sensors.velocity_noise", 3));
        v.push((scenario("payload = { mass = 5.0, inertia = 0.1, offset = @ }\n", ""), "payload.offset", 2));
        let dist = |kind: &str| scenario("", &format!("\n[[disturbances]]\nkind = {kind}\n"));
        v.push((dist("{ type = \"random-bounded\", bound = @, hold = 0.05 }"), "disturbances[0].kind.bound", 3));
        v.push((dist("{ type = \"step\", wrench = @ }"), "disturbances[0].kind.wrench", 3));
        v.push((dist("{ type = \"sine\", amplitude = @, frequency = 1.0 }"), "disturbances[0].kind.amplitude", 3));
        v.push((
            dist("{ type = \"sine\", amplitude = [1.0, 1.0, 1.0], frequency = 1.0, phase = @ }"),
            "disturbances[0].kind.phase",
            3,
        ));
        v.push((scenario("", "\n[[walls]]\ncenter = @\nhalf_extents = [0.1, 1.0]\n"), "walls[0].center", 2));
        v.push((scenario("", "\n[[walls]]\ncenter = [3.0, 0.0]\nhalf_extents = @\n"), "walls[0].half_extents", 2));
        v.push((scenario("", "\n[[floor]]\nmin = @\nmax = [9.0, 9.0]\nmu_scale = 0.5\n"), "floor[0].min", 2));
        v.push((scenario("", "\n[[floor]]\nmin = [8.0, 8.0]\nmax = @\nmu_scale = 0.5\n"), "floor[0].max", 2));
        v.push((
            scenario(
                "",
                "\n[[events]]\nat = 0.5\naction = { type = \"floor-patch\", region = { min = @, max = [9.0, 9.0], mu_scale = 0.5 } }\n",
            ),
            "events[0].action.region.min",
            2,
        ));
        // An inline robot: the walker's own table with its footprint replaced.
        let table = toml::Table::from_iter([("robot".to_string(), toml::Value::try_from(Robot::walker()).unwrap())]);
        let robot = toml::to_string(&table).unwrap();
        let fp = robot.lines().find(|l| l.starts_with("footprint = ")).expect("footprint line").to_string();
        let robot = robot.replace(&fp, "footprint = @");
        let text = scenario("", "").replace("robot = \"walker\"\n", "") + "\n" + &robot;
        v.push((text, "robot.footprint", 2));
        v
    }

    fn leak(s: String) -> &'static str {
        Box::leak(s.into_boxed_str())
    }

    /// A valid value for each field, n entries (positive, small: within every domain).
    fn good(field: &str, n: usize) -> Vec<String> {
        let x = match field {
            f if f.ends_with("region.min") || f.ends_with("floor[0].min") => "8.0",
            f if f.ends_with("max") => "9.0",
            f if f.ends_with("center") => "3.0",
            f if f.contains("offset") || f.contains("velocity") && !f.contains("scale") || f.contains("noise") => "0.0",
            f if f.contains("phase") => "0.0",
            _ => "0.25",
        };
        vec![x.to_string(); n]
    }

    #[test]
    fn the_exact_length_is_accepted() {
        for (text, field, n) in fields() {
            let t = text.replace('@', &format!("[{}]", good(field, n).join(", ")));
            if let Err(e) = Scenario::from_toml(&t) {
                panic!("{field} with {n} values refused: {e}\n{t}");
            }
        }
    }

    #[test]
    fn too_long_too_short_and_wrong_types_are_refused_naming_the_field_and_line() {
        for (text, field, n) in fields() {
            let line = line_of(&text, "@");
            let mut long = good(field, n);
            long.push("1.0".into());
            let mut junk = good(field, n);
            junk.push("\"junk\"".into());
            let short = good(field, n - 1);
            let mut typed = good(field, n);
            typed[0] = "\"x\"".into();
            let mut nested = good(field, n);
            nested[n - 1] = "[1.0]".into();
            for values in [long, junk, short, typed, nested] {
                let t = text.replace('@', &format!("[{}]", values.join(", ")));
                refused(&t, field, line);
            }
        }
    }

    /// Inside a tagged table (`kind = { type = ... }`, also written as a `[table]` over
    /// several lines) serde reports the whole table; the error names the value inside it.
    #[test]
    fn errors_inside_a_tagged_table_name_the_value_and_its_line() {
        let inline = scenario("", "\n[[disturbances]]\nkind = { type = \"step\", wrench = [1.0, 2.0] }\n");
        let line = line_of(&inline, "kind =");
        let e = refused(&inline, "disturbances[0].kind.wrench", line);
        assert!(
            e.to_string().contains(&format!("column {}", inline.lines().nth(line - 1).unwrap().find('[').unwrap() + 1)),
            "{e}"
        );
        // An unknown key is pointed at (its column), naming itself.
        let bogus = inline.replace("wrench = [1.0, 2.0] }", "wrench = [1.0, 2.0, 3.0], bogus = 1 }");
        let e = refused(&bogus, "`bogus`", line);
        assert!(
            e.to_string()
                .contains(&format!("column {}", bogus.lines().nth(line - 1).unwrap().find("bogus").unwrap() + 1)),
            "{e}"
        );
        let multi = scenario(
            "",
            "\n[[disturbances]]\n[disturbances.kind]\ntype = \"step\"\nwrench = [1.0, 2.0, 3.0]\nbogus = 1\n",
        );
        let e = Scenario::from_toml(&multi).expect_err("unknown key accepted");
        assert!(e.to_string().contains("bogus"), "{e}");
        assert_eq!(e.line(), Some(line_of(&multi, "bogus")), "{e}");
        let typed =
            multi.replace("bogus = 1\n", "").replace("wrench = [1.0, 2.0, 3.0]", "wrench = [1.0, \"two\", 3.0]");
        let e = refused(&typed, "disturbances[0].kind.wrench", line_of(&typed, "wrench ="));
        assert!(e.to_string().contains("\"two\""), "{e}");
    }

    #[test]
    fn the_issue_example_names_controller_kd() {
        let text = scenario("", "\n[controller]\nkd = [200, 200, 100, 1, \"junk\"]\n");
        let e = refused(&text, "controller.kd", line_of(&text, "kd ="));
        assert!(e.to_string().contains("5 values given, expected exactly 3"), "{e}");
    }

    #[test]
    fn every_builtin_still_loads() {
        for name in BUILTIN {
            Scenario::builtin(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}

mod bounds {
    use super::*;

    #[test]
    fn a_step_count_beyond_the_bound_is_refused_up_front_naming_dt() {
        // 1e-300: the issue's example, and just above the bound (1 s / 1e9 steps = 1e-9 s).
        for dt in ["1e-300", "9.9e-10"] {
            let text = scenario("", "").replace("dt = 0.001", &format!("dt = {dt}"));
            let t0 = std::time::Instant::now();
            let e = refused(&text, "`dt`", 4);
            assert!(t0.elapsed().as_secs_f64() < 1.0, "refused at once");
            let msg = e.to_string();
            assert!(msg.contains("duration") && msg.contains(&format!("{MAX_STEPS:e}")), "{msg}");
        }
        // A week at 1 ms (6.05e8 steps) stays accepted.
        let text = scenario("", "").replace("duration = 1.0", "duration = 604800.0");
        assert!(Scenario::from_toml(&text).is_ok());
        const { assert!(604800.0 / 1e-3 < MAX_STEPS) };
    }
}
