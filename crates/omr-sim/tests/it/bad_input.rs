//! Every bad input is refused with an error that says what is wrong, and leaves the plant
//! exactly as it was: the next good step is bit-identical to that of a plant that never saw
//! the bad input.

use omr_core::nalgebra::Vector3;
use omr_sim::{
    Action, Disturbance, DisturbanceKind, Envelope, Event, FloorRegion, Frame, Mount, Payload, Plant, PlantOptions,
    Robot, SensorOptions, SimError, Wall, WheelFault, WheelGeometry,
};

fn running() -> Plant {
    let opts = PlantOptions {
        seed: 3,
        disturbances: vec![Disturbance {
            kind: DisturbanceKind::RandomBounded { bound: [5.0, 5.0, 1.0], hold: 0.01, filter: 0.0 },
            start: 0.0,
            end: f64::INFINITY,
            envelope: Envelope::Constant,
            frame: Frame::Body,
        }],
        sensors: SensorOptions { pose_noise: [1e-3; 3], ..SensorOptions::default() },
        ..PlantOptions::default()
    };
    let mut p = Plant::new(Robot::walker(), opts).unwrap();
    for _ in 0..20 {
        p.step_torques(&[1.0, 2.0, 3.0, 4.0]).unwrap();
    }
    p
}

/// `bad` must fail with an error accepted by `check`, and change nothing.
fn refused(bad: impl FnOnce(&mut Plant) -> Result<(), SimError>, check: impl FnOnce(&SimError) -> bool) {
    let mut p = running();
    let mut twin = running();
    let err = bad(&mut p).expect_err("bad input accepted");
    assert!(check(&err), "unexpected error: {err:?}");
    assert!(!err.to_string().is_empty());
    assert_eq!(p.state(), twin.state());
    assert_eq!(format!("{:?}", p.measure()), format!("{:?}", twin.measure()));
    p.step_torques(&[0.5; 4]).unwrap();
    twin.step_torques(&[0.5; 4]).unwrap();
    assert_eq!(p.state(), twin.state(), "state changed by a refused call");
    assert_eq!(format!("{:?}", p.measure()), format!("{:?}", twin.measure()));
}

#[test]
fn bad_wheel_torques() {
    refused(|p| p.step_torques(&[f64::NAN, 0.0, 0.0, 0.0]), |e| matches!(e, SimError::NonFinite { index: 0, .. }));
    refused(|p| p.step_torques(&[0.0, 0.0, f64::INFINITY, 0.0]), |e| matches!(e, SimError::NonFinite { index: 2, .. }));
    refused(
        |p| p.step_torques(&[0.0, f64::NEG_INFINITY, 0.0, 0.0]),
        |e| matches!(e, SimError::NonFinite { index: 1, .. }),
    );
    refused(|p| p.step_torques(&[0.0, 0.0, 0.0, 1e300]), |e| matches!(e, SimError::OutOfRange { index: 3, .. }));
    refused(|p| p.step_torques(&[0.0; 3]), |e| matches!(e, SimError::WrongLength { expected: 4, got: 3 }));
    refused(|p| p.step_torques(&[]), |e| matches!(e, SimError::WrongLength { got: 0, .. }));
    refused(|p| p.step_torques(&[0.0; 5]), |e| matches!(e, SimError::WrongLength { got: 5, .. }));
}

#[test]
fn bad_wrench() {
    refused(
        |p| p.step_wrench(&Vector3::new(0.0, f64::NAN, 0.0)),
        |e| matches!(e, SimError::NonFinite { index: 1, .. }),
    );
    refused(|p| p.step_wrench(&Vector3::new(0.0, 0.0, -1e12)), |e| matches!(e, SimError::OutOfRange { index: 2, .. }));
}

#[test]
fn bad_reset() {
    refused(
        |p| p.reset(&Vector3::new(f64::NAN, 0.0, 0.0), &Vector3::zeros()),
        |e| matches!(e, SimError::NonFinite { what: "q", .. }),
    );
    refused(
        |p| p.reset(&Vector3::zeros(), &Vector3::new(0.0, 0.0, f64::INFINITY)),
        |e| matches!(e, SimError::NonFinite { what: "v", index: 2 }),
    );
    refused(
        |p| p.reset(&Vector3::new(0.0, 1e9, 0.0), &Vector3::zeros()),
        |e| matches!(e, SimError::OutOfRange { what: "q", .. }),
    );
}

#[test]
fn bad_runtime_changes() {
    refused(
        |p| p.set_wheel_fault(4, WheelFault::Stuck),
        |e| matches!(e, SimError::NoSuchWheel { index: 4, wheels: 4 }),
    );
    let bad = Payload { mass: -1.0, inertia: 0.1, offset: [0.0; 2], mount: Mount::Fixed };
    refused(|p| p.set_payload(Some(bad)), |e| field(e, "payload.mass"));
    let bad = Payload { mass: 1.0, inertia: 0.1, offset: [f64::NAN, 0.0], mount: Mount::Fixed };
    refused(|p| p.set_payload(Some(bad)), |e| field(e, "payload.offset[0]"));
    let bad = Payload {
        mass: 1.0,
        inertia: 0.1,
        offset: [0.0; 2],
        mount: Mount::Spring { stiffness: [1.0, 0.0, 1.0], damping: [0.0; 3] },
    };
    refused(|p| p.set_payload(Some(bad)), |e| field(e, "payload.mount.stiffness[1]"));
    let bad = FloorRegion { min: [0.0, 0.0], max: [-1.0, 1.0], mu_scale: 1.0 };
    refused(|p| p.add_floor_region(bad), |e| field(e, "region.max[0]"));
    let bad = FloorRegion { min: [0.0, 0.0], max: [1.0, 1.0], mu_scale: f64::NAN };
    refused(|p| p.add_floor_region(bad), |e| field(e, "region.mu_scale"));
}

fn field(e: &SimError, want: &str) -> bool {
    matches!(e, SimError::InvalidParameter { field, .. } if field == want)
}

fn robot_refused(f: impl FnOnce(&mut Robot), want: &str) {
    let mut r = Robot::walker();
    f(&mut r);
    let e = Plant::new(r, PlantOptions::default()).expect_err("bad robot accepted");
    assert!(field(&e, want), "{want}: got {e:?}");
}

#[test]
fn bad_robots() {
    robot_refused(|r| r.mass = 0.0, "mass");
    robot_refused(|r| r.mass = f64::NAN, "mass");
    robot_refused(|r| r.inertia = -1.0, "inertia");
    robot_refused(|r| r.footprint[1] = 0.0, "footprint[1]");
    robot_refused(|r| r.wheels = WheelGeometry::Mecanum { lx: 0.0, ly: 0.1 }, "wheels.lx");
    robot_refused(
        |r| r.wheels = WheelGeometry::Omni { angles_deg: vec![0.0, 120.0], distance: 0.2 },
        "wheels.angles_deg",
    );
    robot_refused(|r| r.wheels = WheelGeometry::Omni { angles_deg: vec![0.0; 7], distance: 0.2 }, "wheels.angles_deg");
    robot_refused(
        |r| r.wheels = WheelGeometry::Omni { angles_deg: vec![0.0, f64::NAN, 240.0], distance: 0.2 },
        "wheels.angles_deg",
    );
    robot_refused(
        |r| r.wheels = WheelGeometry::Omni { angles_deg: vec![0.0, 120.0, 240.0], distance: -0.2 },
        "wheels.distance",
    );
    // Three wheels all driving the same way cannot turn the robot.
    robot_refused(|r| r.wheels = WheelGeometry::Omni { angles_deg: vec![0.0, 0.0, 0.0], distance: 0.2 }, "wheels");
    robot_refused(|r| r.wheel.radius = 0.0, "wheel.radius");
    robot_refused(|r| r.wheel.inertia = 0.0, "wheel.inertia");
    robot_refused(|r| r.motor.torque_max = f64::INFINITY, "motor.torque_max");
    robot_refused(|r| r.motor.speed_max = f64::NAN, "motor.speed_max");
    robot_refused(|r| r.motor.lag = -0.1, "motor.lag");
    robot_refused(|r| r.ground.mu = -0.1, "ground.mu");
    robot_refused(|r| r.ground.v_smooth = 0.0, "ground.v_smooth");
    robot_refused(|r| r.ground.rolling_coulomb = f64::NAN, "ground.rolling_coulomb");
    robot_refused(
        |r| r.payload = Some(Payload { mass: 1.0, inertia: 0.0, offset: [0.0; 2], mount: Mount::Fixed }),
        "payload.inertia",
    );
}

fn options_refused(f: impl FnOnce(&mut PlantOptions), want: &str) {
    let mut o = PlantOptions::default();
    f(&mut o);
    let e = Plant::new(Robot::walker(), o).expect_err("bad options accepted");
    assert!(field(&e, want), "{want}: got {e:?}");
}

#[test]
fn bad_options() {
    let d =
        |kind| Disturbance { kind, start: 0.0, end: f64::INFINITY, envelope: Envelope::Constant, frame: Frame::Body };
    options_refused(|o| o.dt = 0.0, "dt");
    options_refused(|o| o.dt = -1e-3, "dt");
    options_refused(|o| o.dt = f64::NAN, "dt");
    options_refused(|o| o.dt = 1.0, "dt");
    options_refused(|o| o.substeps = 0, "substeps");
    options_refused(|o| o.sensors.pose_noise[2] = -1.0, "sensors.pose_noise[2]");
    options_refused(|o| o.sensors.velocity_noise[0] = f64::NAN, "sensors.velocity_noise[0]");
    options_refused(|o| o.sensors.delay_steps = 5000, "sensors.delay_steps");
    options_refused(
        |o| {
            o.disturbances = vec![d(DisturbanceKind::RandomBounded { bound: [1.0, -1.0, 0.0], hold: 0.1, filter: 0.0 })]
        },
        "disturbances[0].kind.bound[1]",
    );
    options_refused(
        |o| o.disturbances = vec![d(DisturbanceKind::RandomBounded { bound: [1.0; 3], hold: 0.0, filter: 0.0 })],
        "disturbances[0].kind.hold",
    );
    options_refused(
        |o| o.disturbances = vec![d(DisturbanceKind::Step { wrench: [0.0, f64::NAN, 0.0] })],
        "disturbances[0].kind.wrench[1]",
    );
    options_refused(
        |o| {
            let mut x = d(DisturbanceKind::Step { wrench: [1.0; 3] });
            x.envelope = Envelope::Exponential { time_constant: 0.0 };
            o.disturbances = vec![x];
        },
        "disturbances[0].envelope.time_constant",
    );
    options_refused(
        |o| {
            let mut x = d(DisturbanceKind::Step { wrench: [1.0; 3] });
            x.start = 2.0;
            x.end = 1.0;
            o.disturbances = vec![x];
        },
        "disturbances[0].end",
    );
    options_refused(
        |o| {
            o.events = vec![Event {
                at: 1.0,
                action: Action::WheelFault { wheel: 9, fault: WheelFault::Stuck, detected_after: None },
            }]
        },
        "events[0].action.wheel",
    );
    options_refused(|o| o.events = vec![Event { at: f64::NAN, action: Action::DropPayload }], "events[0].at");
    options_refused(
        |o| o.walls = vec![Wall { center: [0.0, 0.0], half_extents: [0.0, 1.0], angle: 0.0 }],
        "walls[0].half_extents[0]",
    );
    options_refused(
        |o| o.floor = vec![FloorRegion { min: [0.0, 0.0], max: [1.0, 1.0], mu_scale: -1.0 }],
        "floor[0].mu_scale",
    );
}

#[test]
fn torques_beyond_the_motor_limit_are_clamped_not_refused() {
    let mut p = running();
    p.step_torques(&[1e6, -1e6, 0.0, 0.0]).unwrap();
    let w = p.state().wheels;
    assert_eq!((w[0].torque, w[1].torque), (7.0, -7.0));
}
