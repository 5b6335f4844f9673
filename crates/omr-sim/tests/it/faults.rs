//! Faults and events: failed and stuck wheels, payload added and dropped, floor patches,
//! a swaying payload, walls.

use omr_core::nalgebra::Vector3;
use omr_sim::{Action, Event, FloorRegion, GRAVITY, Mount, Payload, Plant, PlantOptions, Robot, Wall, WheelFault};

#[test]
fn zero_torque_wheel_delivers_nothing_and_rolls() {
    let events = vec![Event {
        at: 0.1,
        action: Action::WheelFault { wheel: 2, fault: WheelFault::ZeroTorque, detected_after: None },
    }];
    let mut p = Plant::new(Robot::walker(), PlantOptions { events, ..PlantOptions::default() }).unwrap();
    for k in 0..300 {
        p.step_torques(&[2.0; 4]).unwrap();
        let w = p.state().wheels[2];
        if k < 100 {
            assert_eq!((w.torque, w.fault), (2.0, WheelFault::None));
        } else {
            assert_eq!((w.torque, w.fault), (0.0, WheelFault::ZeroTorque));
            assert!(w.speed > 0.0 && w.slip.abs() < 1e-6, "it still rolls with the ground: {w:?}");
        }
    }
    // Three working wheels of four turn the robot.
    assert!(p.state().q[2].abs() > 1e-3);
}

#[test]
fn stuck_wheel_is_held_at_zero_and_drags() {
    let mut p = Plant::new(Robot::walker(), PlantOptions::default()).unwrap();
    p.reset(&Vector3::zeros(), &Vector3::new(0.5, 0.0, 0.0)).unwrap();
    let mut free = Plant::new(Robot::walker(), PlantOptions::default()).unwrap();
    free.reset(&Vector3::zeros(), &Vector3::new(0.5, 0.0, 0.0)).unwrap();
    p.set_wheel_fault(0, WheelFault::Stuck).unwrap();
    for _ in 0..200 {
        p.step_torques(&[0.0; 4]).unwrap();
        free.step_torques(&[0.0; 4]).unwrap();
        let w = p.state().wheels[0];
        assert_eq!((w.speed, w.torque), (0.0, 0.0));
    }
    // A locked wheel brakes harder than coasting.
    assert!(p.state().q[0] < free.state().q[0]);
    // Repair: it turns again.
    p.set_wheel_fault(0, WheelFault::None).unwrap();
    for _ in 0..50 {
        p.step_torques(&[5.0; 4]).unwrap();
    }
    assert!(p.state().wheels[0].speed > 0.0);
}

#[test]
fn stuck_wheel_with_ideal_wheels_is_a_kinematic_lock() {
    let opts = PlantOptions { friction: false, ..PlantOptions::default() };
    let mut p = Plant::new(Robot::walker(), opts).unwrap();
    p.set_wheel_fault(3, WheelFault::Stuck).unwrap();
    for _ in 0..500 {
        p.step_torques(&[3.0, 3.0, 3.0, 3.0]).unwrap();
    }
    let w = p.state().wheels[3];
    assert_eq!(w.speed, 0.0);
    // The ground under it does not move along its drive direction: the lock is solved at
    // velocity level with a first-order prediction of the step, so a residual of order
    // dt |omega| |v| remains.
    assert!(w.slip.abs() < 1e-4, "{w:?}");
    assert!(p.state().v.norm() > 1e-2, "the other wheels still move the robot");
}

#[test]
fn payload_added_and_dropped_mid_run_moves_the_loads() {
    let payload = Payload { mass: 40.0, inertia: 0.4, offset: [0.2, 0.0], mount: Mount::Fixed };
    let events = vec![
        Event { at: 0.05, action: Action::AddPayload { payload } },
        Event { at: 0.10, action: Action::DropPayload },
    ];
    let robot = Robot::walker();
    let m = robot.mass;
    let mut p = Plant::new(robot, PlantOptions { events, ..PlantOptions::default() }).unwrap();
    let mut seen = [false; 3];
    for k in 0..150 {
        p.step_torques(&[0.0; 4]).unwrap();
        let s = p.state();
        let total: f64 = s.wheels().iter().map(|w| w.normal).sum();
        let front = s.wheels[0].normal + s.wheels[1].normal;
        match k {
            0..=49 => {
                assert!(s.payload.is_none() && (total - m * GRAVITY).abs() < 1e-9);
                seen[0] = true;
            }
            50..=99 => {
                assert!(s.payload.is_some() && (total - (m + 40.0) * GRAVITY).abs() < 1e-6);
                assert!(front > 0.5 * total + 1.0, "payload forward loads the front wheels");
                seen[1] = true;
            }
            _ => {
                assert!(s.payload.is_none() && (total - m * GRAVITY).abs() < 1e-9);
                seen[2] = true;
            }
        }
    }
    assert_eq!(seen, [true; 3]);
}

#[test]
fn swaying_payload_lags_under_acceleration() {
    let mut r = Robot::walker();
    r.payload = Some(Payload {
        mass: 30.0,
        inertia: 0.3,
        offset: [0.0, 0.0],
        mount: Mount::Spring { stiffness: [3000.0, 3000.0, 100.0], damping: [60.0, 60.0, 2.0] },
    });
    let mut p = Plant::new(r, PlantOptions::default()).unwrap();
    for _ in 0..200 {
        p.step_wrench(&Vector3::new(200.0, 0.0, 0.0)).unwrap();
    }
    let s = p.state();
    let off = s.payload.unwrap().offset;
    // Quasi-static lag: the spring carries m_p a, a ~ F / (m + m_p).
    let a = 200.0 / (90.0 + 30.0);
    let want = -30.0 * a / 3000.0;
    assert!(off[0] < 0.5 * want && off[0] > 2.0 * want, "payload offset {off:?}, expected about {want}");
    // The load shifts back with it.
    assert!(s.wheels[2].normal + s.wheels[3].normal > s.wheels[0].normal + s.wheels[1].normal);
}

#[test]
fn floor_patch_event_scales_mu_under_the_wheels() {
    let ice = FloorRegion { min: [-1.0, -1.0], max: [1.0, 1.0], mu_scale: 0.1 };
    let carpet = FloorRegion { min: [-1.0, -1.0], max: [0.0, 1.0], mu_scale: 1.5 };
    let events = vec![Event { at: 0.01, action: Action::FloorPatch { region: ice } }];
    let opts = PlantOptions { events, floor: vec![carpet], ..PlantOptions::default() };
    let mut p = Plant::new(Robot::walker(), opts).unwrap();
    p.step_torques(&[0.0; 4]).unwrap();
    let mu: Vec<f64> = p.state().wheels().iter().map(|w| w.mu).collect();
    // Rear wheels (x < 0) on the carpet, front ones on plain floor.
    for (m, want) in mu.iter().zip([0.6, 0.6, 0.9, 0.9]) {
        assert!((m - want).abs() < 1e-12, "{mu:?}");
    }
    for _ in 0..20 {
        p.step_torques(&[0.0; 4]).unwrap();
    }
    let mu: Vec<f64> = p.state().wheels().iter().map(|w| w.mu).collect();
    assert!(mu.iter().all(|m| (m - 0.06).abs() < 1e-12), "the later patch wins: {mu:?}");
    // A reset removes patches added at run time.
    p.reset(&Vector3::zeros(), &Vector3::zeros()).unwrap();
    p.step_torques(&[0.0; 4]).unwrap();
    assert_eq!(p.state().wheels[0].mu, 0.6);
}

#[test]
fn a_wall_stops_the_robot() {
    let wall = Wall { center: [1.0, 0.0], half_extents: [0.05, 2.0], angle: 0.0 };
    let mut p = Plant::new(Robot::walker(), PlantOptions { walls: vec![wall], ..PlantOptions::default() }).unwrap();
    for _ in 0..4000 {
        p.step_wrench(&Vector3::new(150.0, 0.0, 0.0)).unwrap();
    }
    let x = p.state().q[0];
    // Footprint half length 0.35 m, wall face at 0.95 m.
    assert!(x < 0.95 - 0.35 + 0.01 && x > 0.5, "x = {x}");
    assert!(p.state().v[0].abs() < 0.05);
}
