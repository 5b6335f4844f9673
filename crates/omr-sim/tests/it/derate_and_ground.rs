//! The motor-derating and floor-change events: a derated motor delivers at most the
//! derated torque (and full torque again once restored), a new floor changes the traction
//! limit and the rolling losses to the new values, a reset undoes both, and bad values are
//! refused naming the field with the plant unchanged.

use omr_core::nalgebra::Vector3;
use omr_sim::{Action, Event, GRAVITY, Ground, Plant, PlantOptions, Robot, SimError};

#[test]
fn derated_motors_deliver_the_derated_torque_until_restored() {
    let robot = Robot::walker();
    let t_max = robot.motor.torque_max;
    let events = vec![
        Event { at: 0.01, action: Action::MotorDerate { scale: 0.25 } },
        Event { at: 0.02, action: Action::MotorDerate { scale: 1.0 } },
    ];
    let mut p = Plant::new(robot, PlantOptions { events, ..PlantOptions::default() }).unwrap();
    for k in 0..30 {
        // Above the rated limit: the motor clips to whatever its limit is now.
        p.step_torques(&[100.0, -100.0, 100.0, -100.0]).unwrap();
        let want = if (10..20).contains(&k) { 0.25 * t_max } else { t_max };
        for (i, w) in p.state().wheels().iter().enumerate() {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            assert!((w.torque - sign * want).abs() < 1e-12, "step {k} wheel {i}: {}", w.torque);
        }
    }
    p.set_motor_derate(0.5).unwrap();
    assert_eq!(p.motor_derate(), 0.5);
    p.reset(&Vector3::zeros(), &Vector3::zeros()).unwrap();
    assert_eq!(p.motor_derate(), 1.0, "a reset restores the rated torque");
}

#[test]
fn a_new_floor_sets_traction_and_losses() {
    let robot = Robot::walker();
    let (m, old) = (robot.mass, robot.ground);
    let ice = Ground { mu: 0.1, rolling_coulomb: 0.0, rolling_viscous: 0.0, roller_viscous: 0.0, ..old };
    let events = vec![Event { at: 0.0, action: Action::Ground { ground: ice } }];
    let mut coast = Plant::new(robot.clone(), PlantOptions { events, ..PlantOptions::default() }).unwrap();
    let mut rough = Plant::new(robot, PlantOptions::default()).unwrap();
    for p in [&mut coast, &mut rough] {
        p.reset(&Vector3::zeros(), &Vector3::new(0.5, 0.0, 0.0)).unwrap();
        for _ in 0..100 {
            p.step_torques(&[0.0; 4]).unwrap();
        }
    }
    assert_eq!(coast.ground(), &ice);
    // Lossless floor: the robot coasts at 0.5 m/s (to the solver's round-off).
    assert!((coast.state().v[0] - 0.5).abs() < 1e-9, "{:?}", coast.state().v);
    // The indoor floor brakes it: at least the Coulomb rolling resistance c_rr m g over the
    // 0.1 s (tanh near 1 at 0.5 m/s >> v_smooth), so dv >= 0.1 c_rr g / (1 + wheel inertia).
    let dv = 0.5 - rough.state().v[0];
    assert!(dv > 0.5 * 0.1 * old.rolling_coulomb * GRAVITY, "{dv}");
    // The traction limit under every wheel is the new mu times its load.
    let w = coast.state().wheels[0];
    assert_eq!(w.mu, 0.1);
    assert!((coast.state().wheels().iter().map(|w| w.normal).sum::<f64>() - m * GRAVITY).abs() < 1e-9);
    coast.reset(&Vector3::zeros(), &Vector3::zeros()).unwrap();
    assert_eq!(coast.ground(), &old, "a reset brings the robot's own floor back");
}

#[test]
fn bad_derating_and_floors_are_refused_naming_the_field() {
    let mut p = Plant::new(Robot::walker(), PlantOptions::default()).unwrap();
    for bad in [-0.1, 1.5, f64::NAN, f64::INFINITY] {
        let e = p.set_motor_derate(bad).unwrap_err();
        assert!(matches!(&e, SimError::InvalidParameter { field, .. } if field == "scale"), "{e}");
        assert_eq!(p.motor_derate(), 1.0);
    }
    let g = *p.ground();
    let e = p.set_ground(Ground { mu: -1.0, ..g }).unwrap_err();
    assert!(matches!(&e, SimError::InvalidParameter { field, .. } if field == "ground.mu"), "{e}");
    let e = p.set_ground(Ground { v_smooth: 0.0, ..g }).unwrap_err();
    assert!(matches!(&e, SimError::InvalidParameter { field, .. } if field == "ground.v_smooth"), "{e}");
    assert_eq!(p.ground(), &g);
    // As events: refused when the plant is built, naming the event.
    for (action, field) in [
        (Action::MotorDerate { scale: 2.0 }, "events[0].action.scale"),
        (
            Action::Ground { ground: Ground { rolling_viscous: f64::NAN, ..g } },
            "events[0].action.ground.rolling_viscous",
        ),
    ] {
        let opts = PlantOptions { events: vec![Event { at: 1.0, action }], ..PlantOptions::default() };
        let e = Plant::new(Robot::walker(), opts).unwrap_err();
        assert!(matches!(&e, SimError::InvalidParameter { field: f, .. } if f == field), "{e}");
    }
}
