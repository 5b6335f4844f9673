//! A bad scenario file is refused with an error naming the field and the line (and column):
//! syntax errors, unknown or misspelt keys at any depth, wrong types, missing fields,
//! unknown presets and names, and values out of their domain (checked after parsing and
//! traced back to where they are written).

use omr_sim::{Scenario, ScenarioError};

const GOOD: &str = r#"name = "t"
robot = "walker"
duration = 10.0
reference = { type = "circle", radius = 1.0, period = 20.0 }

[controller]
kd = [200.0, 200.0, 100.0]

[[disturbances]]
kind = { type = "random-bounded", bound = [3.0, 3.0, 2.0], hold = 0.05 }
"#;

/// The error for `GOOD` with `from` replaced by `to`, its message, and its line.
fn refuse(from: &str, to: &str) -> (ScenarioError, String, usize) {
    assert!(GOOD.contains(from), "{from}");
    let text = GOOD.replacen(from, to, 1);
    let e = Scenario::from_toml(&text).expect_err(&text);
    let msg = e.to_string();
    let line = e.line().unwrap_or_else(|| panic!("no line in {msg}"));
    (e, msg, line)
}

#[test]
fn the_good_file_parses() {
    let sc = Scenario::from_toml(GOOD).unwrap();
    assert_eq!((sc.name.as_str(), sc.duration, sc.dt, sc.control_ratio()), ("t", 10.0, 1e-3, 1));
}

#[test]
fn unknown_top_level_field() {
    let (_, msg, line) = refuse("duration = 10.0", "duration = 10.0\nduraton = 3");
    assert_eq!(line, 4, "{msg}");
    assert!(msg.starts_with("line 4, column 1: unknown field `duraton`"), "{msg}");
}

#[test]
fn unknown_nested_fields() {
    let (_, msg, line) = refuse("radius = 1.0", "radius = 1.0, radus = 2.0");
    assert_eq!(line, 4, "{msg}");
    assert!(msg.contains("radus"), "{msg}");
    let (_, msg, line) = refuse("kd = [200.0, 200.0, 100.0]", "kd = [200.0, 200.0, 100.0]\nkp = 3");
    assert_eq!(line, 8, "{msg}");
    assert!(msg.contains("unknown field `kp`"), "{msg}");
    let (_, msg, line) = refuse("hold = 0.05", "hold = 0.05, hodl = 1");
    assert_eq!(line, 10, "{msg}");
    assert!(msg.contains("hodl"), "{msg}");
}

#[test]
fn wrong_type_missing_field_syntax() {
    let (_, msg, line) = refuse("duration = 10.0", "duration = \"long\"");
    assert_eq!(line, 3, "{msg}");
    assert!(msg.contains("line 3, column 12"), "{msg}");
    let (e, msg, line) = refuse("kd = [200.0, 200.0, 100.0]", "kd = [200.0, 200.0]");
    assert_eq!((line, e.field()), (7, Some("controller.kd")), "{msg}");
    assert!(msg.starts_with("line 7, column 6: `controller.kd`: invalid length 2"), "{msg}");
    let (_, msg, line) = refuse("radius = 1.0, ", "");
    assert_eq!(line, 4, "{msg}");
    assert!(msg.contains("missing field `radius`"), "{msg}");
    let (_, msg, line) = refuse("[controller]", "[controller");
    assert_eq!(line, 6, "{msg}");
    let (_, msg, line) = refuse("\"circle\"", "\"spiral\"");
    assert_eq!(line, 4, "{msg}");
    assert!(msg.contains("spiral"), "{msg}");
    let (_, msg, line) = refuse("\"walker\"", "\"walkr\"");
    assert_eq!(line, 2, "{msg}");
    assert!(msg.contains("unknown robot preset `walkr`"), "{msg}");
}

#[test]
fn values_out_of_their_domain_name_the_field_and_its_line() {
    for (from, to, field, line) in [
        ("duration = 10.0", "duration = -1.0", "duration", 3),
        ("period = 20.0", "period = 0.0", "reference.period", 4),
        ("hold = 0.05", "hold = -0.05", "disturbances[0].kind.hold", 10),
        ("bound = [3.0, 3.0, 2.0]", "bound = [3.0, -3.0, 2.0]", "disturbances[0].kind.bound[1]", 10),
        ("kd = [200.0, 200.0, 100.0]", "kd = [200.0, -1.0, 100.0]", "controller.kd", 7),
        ("duration = 10.0", "duration = 10.0\ncontrol_rate = 300.0", "control_rate", 4),
        ("duration = 10.0", "duration = 10.0\ndt = 0.5", "dt", 4),
        ("duration = 10.0", "duration = 10.0\ntransient = 20.0", "transient", 4),
        (
            "duration = 10.0",
            "duration = 10.0\npayload = { mass = 0.0, inertia = 1.0, offset = [0, 0] }",
            "payload.mass",
            4,
        ),
    ] {
        let (e, msg, l) = refuse(from, to);
        assert_eq!(e.field(), Some(field), "{msg}");
        assert_eq!(l, line, "{msg}");
        assert!(msg.contains(&format!("invalid `{field}`")), "{msg}");
    }
}

#[test]
fn events_and_inline_robots_are_located_too() {
    let text =
        format!("{GOOD}\n[[events]]\nat = 1.0\naction = {{ type = \"wheel-fault\", wheel = 7, fault = \"stuck\" }}\n");
    let e = Scenario::from_toml(&text).unwrap_err();
    assert_eq!((e.field(), e.line()), (Some("events[0].action.wheel"), Some(14)), "{e}");
    // The youbot written out inline, its sub-tables under `robot.`.
    let robot = toml::to_string(&omr_sim::Robot::youbot()).unwrap().replace("\n[", "\n[robot.");
    let text = GOOD.replace("robot = \"walker\"\n", "") + "\n[robot]\n" + &robot;
    let sc = Scenario::from_toml(&text).unwrap();
    assert_eq!(sc.robot(), omr_sim::Robot::youbot());
    let text = text.replace("mass = 22.0", "mass = -22.0");
    let e = Scenario::from_toml(&text).unwrap_err();
    assert_eq!(e.field(), Some("robot.mass"), "{e}");
    let at = text.lines().position(|l| l.starts_with("mass = -22")).unwrap() + 1;
    assert_eq!(e.line(), Some(at), "{e}");
    assert!(e.to_string().contains("invalid `robot.mass`"), "{e}");
}

#[test]
fn unknown_names() {
    assert!(matches!(Scenario::builtin("nope"), Err(ScenarioError::UnknownScenario(_))));
    let sc = Scenario::from_toml(GOOD).unwrap();
    let e = omr_sim::run(&sc, "lqr", &Default::default()).unwrap_err();
    assert!(e.to_string().contains("unknown controller `lqr`"), "{e}");
}

#[test]
fn mangled_files_are_refused_without_panicking() {
    // Every built-in with one character deleted, or replaced by one of a few troublemakers,
    // at spread-out positions: parsing returns Ok or an error, never panics.
    for name in omr_sim::BUILTIN {
        let text = omr_sim::scenario::builtin_source(name).unwrap();
        let chars: Vec<char> = text.chars().collect();
        let step = (chars.len() / 150).max(1);
        for at in (0..chars.len()).step_by(step) {
            for with in [None, Some('-'), Some('['), Some('"'), Some('9'), Some('é'), Some('\n')] {
                let mut m = chars.clone();
                match with {
                    None => {
                        m.remove(at);
                    }
                    Some(c) => m[at] = c,
                }
                let s: String = m.into_iter().collect();
                if let Err(e) = Scenario::from_toml(&s) {
                    assert!(!e.to_string().is_empty());
                }
            }
        }
    }
}
