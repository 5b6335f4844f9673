//! Scenarios that change one thing: `[robot] preset = ...` plus a subset of fields, and
//! `key=value` overrides; the result is what writing the change out in full gives, and a
//! bad override is refused naming its key (and, for a typo, the keys it could have been).

use omr_sim::overrides::{Override, OverrideError, merge};
use omr_sim::scenario::builtin_source;
use omr_sim::{Robot, RobotSpec, RunOptions, Scenario, ScenarioError, WheelGeometry, run};

fn table(text: &str) -> toml::Table {
    toml::from_str(text).unwrap()
}

#[test]
fn tables_merge_arrays_replace_and_a_new_tag_replaces_the_table() {
    let mut base = table("a = 1\nv = [1, 2, 3]\n[t]\nx = 1\ny = 2\n[w]\nkind = \"mecanum\"\nlx = 1.0\n");
    merge(&mut base, table("v = [9]\nnew = true\n[t]\ny = 5\n[w]\nkind = \"omni\"\ndistance = 2.0\n"));
    assert_eq!(base, table("a = 1\nv = [9]\nnew = true\n[t]\nx = 1\ny = 5\n[w]\nkind = \"omni\"\ndistance = 2.0\n"));
    // Same tag: merged.
    let mut base = table("[w]\nkind = \"mecanum\"\nlx = 1.0\nly = 2.0\n");
    merge(&mut base, table("[w]\nkind = \"mecanum\"\nly = 3.0\n"));
    assert_eq!(base, table("[w]\nkind = \"mecanum\"\nlx = 1.0\nly = 3.0\n"));
}

const HEAD: &str = "name = \"x\"\nduration = 1.0\nreference = { type = \"circle\", radius = 1.0, period = 10.0 }\n";

#[test]
fn a_preset_with_some_fields_is_the_preset_with_those_changed() {
    let sc = Scenario::from_toml(&format!(
        "{HEAD}[robot]\npreset = \"walker\"\nmass = 95.0\nfootprint = [0.4, 0.3]\n[robot.ground]\nrolling_coulomb = 0.0\n"
    ))
    .unwrap();
    let mut want = Robot::walker();
    want.mass = 95.0;
    want.footprint = [0.4, 0.3];
    want.ground.rolling_coulomb = 0.0;
    assert_eq!(sc.robot(), want);
    assert_eq!(sc.robot, RobotSpec::Inline(Box::new(want.clone())));
    // It round-trips as the whole robot.
    assert_eq!(Scenario::from_toml(&sc.to_toml().unwrap()).unwrap(), sc);
    // The same change through `Robot::with_fields`.
    assert_eq!(
        Robot::with_fields("walker", table("mass = 95.0\nfootprint = [0.4, 0.3]\n[ground]\nrolling_coulomb = 0.0\n"))
            .unwrap(),
        want
    );
    // Another kind of wheels replaces the preset's whole.
    let r = Robot::with_fields(
        "walker",
        table("[wheels]\nkind = \"omni\"\nangles_deg = [0.0, 120.0, 240.0]\ndistance = 0.3\n"),
    )
    .unwrap();
    assert_eq!(r.wheels, WheelGeometry::Omni { angles_deg: vec![0.0, 120.0, 240.0], distance: 0.3 });
    // A preset alone is the preset.
    let sc = Scenario::from_toml(&format!("{HEAD}[robot]\npreset = \"youbot\"\n")).unwrap();
    assert_eq!(sc.robot, RobotSpec::Preset("youbot".into()));
}

#[test]
fn a_bad_preset_table_is_refused_naming_what_is_wrong() {
    for (robot, needles) in [
        ("[robot]\npreset = \"r2d2\"\nmass = 1.0\n", &["r2d2", "walker"][..]),
        ("[robot]\npreset = 3\n", &["preset"][..]),
        (
            "[robot]\npreset = \"walker\"\n[robot.ground]\nrolling_colomb = 0.0\n",
            &["rolling_colomb", "rolling_coulomb"][..],
        ),
        ("[robot]\npreset = \"walker\"\nmass = \"heavy\"\n", &["invalid type"][..]),
    ] {
        let e = Scenario::from_toml(&format!("{HEAD}{robot}")).unwrap_err();
        assert!(matches!(e, ScenarioError::Parse { line: Some(_), .. }), "{robot}: {e:?}");
        for n in needles {
            assert!(e.to_string().contains(n), "{robot}: `{e}` does not name {n}");
        }
    }
    // Values are validated after the merge, naming the field.
    let e = Scenario::from_toml(&format!("{HEAD}[robot]\npreset = \"walker\"\nmass = -1.0\n")).unwrap_err();
    assert!(e.to_string().contains("robot.mass"), "{e}");
}

#[test]
fn override_values_are_toml_and_bad_text_is_refused() {
    let p = |s: &str| Override::parse(s).unwrap().value;
    assert_eq!(p("a.b=0"), toml::Value::Integer(0));
    assert_eq!(p("a = 0.5 "), toml::Value::Float(0.5));
    assert_eq!(p("kd=[300,300,150]"), toml::Value::Array(vec![300.into(), 300.into(), 150.into()]));
    assert_eq!(p("robot=youbot"), toml::Value::String("youbot".into()));
    assert_eq!(p("robot=\"rosbot-xl\""), toml::Value::String("rosbot-xl".into()));
    assert_eq!(
        p("r={ type = \"circle\", radius = 2.0 }"),
        toml::Value::Table(table("type = \"circle\"\nradius = 2.0"))
    );
    assert_eq!(Override::parse("a.b_c-d=1").unwrap().key, "a.b_c-d");
    for bad in ["nokey", "=1", "a..b=1", "a b=1", "a=", "a=[1,", "a=1 2"] {
        assert!(matches!(Override::parse(bad), Err(OverrideError::Syntax { .. })), "{bad}");
    }
}

fn with(name: &str, sets: &[&str]) -> Result<Scenario, ScenarioError> {
    let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    Scenario::from_toml_with(builtin_source(name).unwrap(), &o)
}

#[test]
fn overrides_give_what_the_change_written_out_gives() {
    let sc =
        with("paper-fig4", &["robot.ground.rolling_coulomb=0", "controller.kd=[300,300,150]", "duration=2"]).unwrap();
    let mut robot = Robot::walker();
    robot.ground.rolling_coulomb = 0.0;
    assert_eq!(sc.robot(), robot);
    assert_eq!(sc.controller.kd, Some([300.0, 300.0, 150.0]));
    assert_eq!(sc.duration, 2.0);
    // The same scenario written out by hand.
    let text = builtin_source("paper-fig4")
        .unwrap()
        .replace("robot = \"walker\"", "robot = { preset = \"walker\", ground = { rolling_coulomb = 0.0 } }")
        .replace("duration = 100.0", "duration = 2.0")
        .replace("kd = [200.0, 200.0, 100.0]", "kd = [300.0, 300.0, 150.0]");
    let by_hand = Scenario::from_toml(&text).unwrap();
    assert_eq!(by_hand, sc, "{text}");
    let opts = RunOptions { sample_rate: 0.0, ..RunOptions::default() };
    assert_eq!(
        run(&sc, "rbf", &opts).unwrap().metrics.position_rms,
        run(&by_hand, "rbf", &opts).unwrap().metrics.position_rms
    );
    // Later overrides win; a table value merges.
    let sc = with("paper-fig4", &["controller.kd=[1,1,1]", "controller={ kd = [2, 2, 2] }"]).unwrap();
    assert_eq!((sc.controller.kd, sc.controller.lam), (Some([2.0; 3]), Some([0.5; 3])));
    // No override: the file as it is.
    assert_eq!(with("circle", &[]).unwrap(), Scenario::builtin("circle").unwrap());
}

#[test]
fn a_bad_override_is_refused_naming_its_key() {
    let refused = |sets: &[&str], key: &str, needles: &[&str]| {
        let e = with("paper-fig4", sets).unwrap_err();
        let ScenarioError::Override { key: k, message } = &e else { panic!("{sets:?}: {e:?}") };
        assert_eq!(k, key);
        for n in needles {
            assert!(message.contains(n), "{sets:?}: `{message}` does not name {n}");
        }
    };
    refused(
        &["robot.ground.rolling_colomb=0"],
        "robot.ground.rolling_colomb",
        &["unknown field `rolling_colomb`", "`mu`", "`v_smooth`", "did you mean `rolling_coulomb`"],
    );
    refused(&["controller.kdd=[1,2,3]"], "controller.kdd", &["`kd`", "`gamma`", "did you mean `kd`"]);
    refused(&["durration=3"], "durration", &["did you mean `duration`"]);
    refused(&["duration=-1"], "duration", &["invalid `duration`", "positive"]);
    refused(&["controller.kd=[300,300]"], "controller.kd", &["length 2", "3"]);
    refused(&["robot=r2d2"], "robot", &["r2d2", "walker"]);
    refused(&["duration.x=1"], "duration.x", &["`duration` is a number, not a table"]);
    // A good override before the bad one changes nothing either: the whole call fails.
    refused(&["duration=2", "seed=-1"], "seed", &["`-1`", "u64"]);
    // No line: the text it would point into is not the user's.
    assert!(!with("paper-fig4", &["duration=-1"]).unwrap_err().to_string().contains("line"));
}
