//! A wheel failure its motor driver reports (`Action::WheelFault::detected_after`,
//! `Plant::report_wheel_fault`): until the report the allocation keeps commanding the dead
//! wheel; from the report on it commands it zero and the other wheels produce the whole
//! demand (checked against the published mecanum geometry written out here), the sensor
//! frames flag it, a repair or a reset withdraws it, and bad reports are refused.

use omr_core::nalgebra::Vector3;
use omr_sim::{Action, Event, Plant, PlantOptions, Robot, SimError, WheelFault, WheelGeometry};

const TAU: [f64; 3] = [20.0, -10.0, 3.0];

/// `sum_i (t_i / r) [dx, dy, px dy - py dx]` for the walker's mecanum wheels (front-left,
/// front-right, rear-left, rear-right; drive vectors (1, -1), (1, 1), (1, 1), (1, -1)).
fn wrench_of(robot: &Robot, commands: &[f64]) -> [f64; 3] {
    let WheelGeometry::Mecanum { lx, ly } = robot.wheels else { panic!("the walker is mecanum") };
    let p = [[lx, ly], [lx, -ly], [-lx, ly], [-lx, -ly]];
    let d = [[1.0, -1.0], [1.0, 1.0], [1.0, 1.0], [1.0, -1.0]];
    let mut w = [0.0; 3];
    for i in 0..4 {
        let f = commands[i] / robot.wheel.radius;
        w[0] += f * d[i][0];
        w[1] += f * d[i][1];
        w[2] += f * (p[i][0] * d[i][1] - p[i][1] * d[i][0]);
    }
    w
}

fn commands(p: &Plant) -> Vec<f64> {
    p.state().wheels().iter().map(|w| w.command).collect()
}

fn assert_delivers(robot: &Robot, c: &[f64], what: &str) {
    let w = wrench_of(robot, c);
    for k in 0..3 {
        assert!((w[k] - TAU[k]).abs() < 1e-9 * 20.0, "{what}: commands {c:?} make {w:?}, not {TAU:?}");
    }
}

#[test]
fn a_reported_wheel_is_left_out_of_the_allocation() {
    let robot = Robot::walker();
    let fault = Action::WheelFault { wheel: 1, fault: WheelFault::ZeroTorque, detected_after: Some(0.05) };
    let opts = PlantOptions { events: vec![Event { at: 0.1, action: fault }], ..PlantOptions::default() };
    let dt = opts.dt;
    let mut p = Plant::new(robot.clone(), opts).unwrap();
    let tau = Vector3::from(TAU);
    let mut seen = [false; 3];
    for k in 0..300 {
        p.step_wrench(&tau).unwrap();
        let t = k as f64 * dt;
        let (c, w1) = (commands(&p), p.state().wheels[1]);
        assert_delivers(&robot, &c, &format!("step {k}"));
        // The step that starts at 0.15 s takes the report in; the allocation, made at the
        // start of each step, acts on it from the next step on (one control period later).
        if t < 0.15 - 0.5 * dt {
            // Before the report (failed or not), all four wheels share the demand.
            assert!(c.iter().all(|x| x.abs() > 1e-3), "step {k}: {c:?}");
            assert!(!w1.reported && p.measure().wheel_ok[1], "step {k}");
            seen[usize::from(t >= 0.1 - 0.5 * dt)] = true;
        } else if t < 0.15 + 0.5 * dt {
            assert!(c[1].abs() > 1e-3 && w1.reported, "step {k}: {c:?}");
        } else {
            assert_eq!((c[1], w1.reported, w1.fault), (0.0, true, WheelFault::ZeroTorque), "step {k}");
            assert!(!p.measure().wheel_ok[1] && p.measure().wheel_ok[0], "step {k}: {:?}", p.measure().wheel_ok);
            seen[2] = true;
        }
    }
    assert_eq!(seen, [true; 3]);

    // Repaired: the report is withdrawn and the wheel takes its share again.
    p.set_wheel_fault(1, WheelFault::None).unwrap();
    p.step_wrench(&tau).unwrap();
    let c = commands(&p);
    assert!(!p.state().wheels[1].reported && c[1].abs() > 1e-3, "{c:?}");
    assert_delivers(&robot, &c, "repaired");

    // A reset rewinds it all: the fault comes back at 0.1 s, its report at 0.15 s.
    p.report_wheel_fault(2, true).unwrap();
    p.reset(&Vector3::zeros(), &Vector3::zeros()).unwrap();
    p.step_wrench(&tau).unwrap();
    assert!(commands(&p).iter().all(|x| x.abs() > 1e-3) && p.state().wheels().iter().all(|w| !w.reported));
}

#[test]
fn a_fault_repaired_before_its_report_is_not_reported() {
    let events = vec![
        Event {
            at: 0.1,
            action: Action::WheelFault { wheel: 0, fault: WheelFault::Stuck, detected_after: Some(0.05) },
        },
        Event { at: 0.12, action: Action::WheelFault { wheel: 0, fault: WheelFault::None, detected_after: None } },
    ];
    let mut p = Plant::new(Robot::walker(), PlantOptions { events, ..PlantOptions::default() }).unwrap();
    for _ in 0..300 {
        p.step_wrench(&Vector3::from(TAU)).unwrap();
        assert!(!p.state().wheels[0].reported && p.state().wheels[0].command.abs() > 1e-3);
    }
}

/// The report of the first failure is still due when the wheel is repaired and fails again,
/// this time unreported: the stale report must not flag the second failure.
#[test]
fn a_report_belongs_to_the_fault_it_was_made_for() {
    let fault =
        |at, fault, detected_after| Event { at, action: Action::WheelFault { wheel: 0, fault, detected_after } };
    let events = vec![
        fault(0.1, WheelFault::ZeroTorque, Some(0.05)),
        fault(0.12, WheelFault::None, None),
        fault(0.13, WheelFault::ZeroTorque, None),
    ];
    let mut p = Plant::new(Robot::walker(), PlantOptions { events, ..PlantOptions::default() }).unwrap();
    for k in 0..300 {
        p.step_wrench(&Vector3::from(TAU)).unwrap();
        assert!(!p.state().wheels[0].reported && p.measure().wheel_ok[0], "step {k}");
    }
    assert_eq!(p.state().wheels[0].fault, WheelFault::ZeroTorque);
}

#[test]
fn three_omni_wheels_keep_every_wheel_when_one_is_reported() {
    // Two omni wheels cannot make every wrench: the allocation stays as it was.
    let robot = Robot {
        wheels: WheelGeometry::Omni { angles_deg: vec![30.0, 150.0, 270.0], distance: 0.25 },
        ..Robot::walker()
    };
    let mut p = Plant::new(robot, PlantOptions::default()).unwrap();
    p.step_wrench(&Vector3::from(TAU)).unwrap();
    let before = commands(&p);
    p.report_wheel_fault(1, true).unwrap();
    p.step_wrench(&Vector3::from(TAU)).unwrap();
    assert!(p.state().wheels[1].reported && !p.measure().wheel_ok[1]);
    assert_eq!(commands(&p), before);
}

#[test]
fn bad_reports_are_refused() {
    let mut p = Plant::new(Robot::walker(), PlantOptions::default()).unwrap();
    p.step_wrench(&Vector3::from(TAU)).unwrap();
    let before = commands(&p);
    assert!(matches!(p.report_wheel_fault(4, true), Err(SimError::NoSuchWheel { index: 4, wheels: 4 })));
    p.step_wrench(&Vector3::from(TAU)).unwrap();
    assert_eq!(commands(&p), before, "nothing changed");
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let fault = Action::WheelFault { wheel: 0, fault: WheelFault::ZeroTorque, detected_after: Some(bad) };
        let opts = PlantOptions { events: vec![Event { at: 0.1, action: fault }], ..PlantOptions::default() };
        let e = Plant::new(Robot::walker(), opts).unwrap_err().to_string();
        assert!(e.contains("detected_after"), "{bad}: {e}");
    }
}

#[test]
fn scenario_files_spell_it_detected_after() {
    let sc = omr_sim::Scenario::from_toml(&circle_with("detected_after = 0.02")).unwrap();
    let want = Action::WheelFault { wheel: 1, fault: WheelFault::ZeroTorque, detected_after: Some(0.02) };
    assert_eq!(sc.events.last().map(|e| &e.action), Some(&want));
    let e = omr_sim::Scenario::from_toml(&circle_with("detected_after = -1.0")).unwrap_err().to_string();
    assert!(e.contains("detected_after"), "{e}");
}

/// The built-in `circle` with one more event: wheel 1 fails at 5 s, with `extra` in its action.
fn circle_with(extra: &str) -> String {
    let mut text = omr_sim::scenario::builtin_source("circle").unwrap().to_string();
    text.push_str(&format!(
        "\n[[events]]\nat = 5.0\naction = {{ type = \"wheel-fault\", wheel = 1, fault = \"zero-torque\", {extra} }}\n"
    ));
    text
}
