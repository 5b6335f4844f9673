//! Without input, the kinetic energy (chassis, wheels, payload) never rises.

use omr_core::nalgebra::Vector3;
use omr_sim::{Mount, Payload, Plant, PlantOptions, Robot};

fn check(robot: Robot, v0: Vector3<f64>, steps: usize) {
    let mut plant = Plant::new(robot, PlantOptions::default()).unwrap();
    plant.reset(&Vector3::new(0.3, -0.2, 0.7), &v0).unwrap();
    let zero = vec![0.0; plant.wheel_count()];
    let e0 = plant.kinetic_energy();
    let mut prev = e0;
    for k in 0..steps {
        plant.step_torques(&zero).unwrap();
        let e = plant.kinetic_energy();
        assert!(e <= prev * (1.0 + 1e-12) + 1e-12, "{}: energy rose at step {k}: {prev} -> {e}", plant.robot().name);
        prev = e;
    }
    eprintln!("{}: v0 {v0:?}: E {e0:.4} J -> {prev:.4} J after {steps} steps", plant.robot().name);
    assert!(prev < e0);
}

#[test]
fn kinetic_energy_never_rises_without_input() {
    let vs = [
        Vector3::new(0.8, 0.0, 0.0),
        Vector3::new(0.3, -0.6, 0.0),
        Vector3::new(0.0, 0.0, 2.0),
        Vector3::new(-0.5, 0.4, -1.5),
    ];
    for v in vs {
        check(Robot::walker(), v, 3000);
        check(Robot::rosbot_xl(), v, 3000);
    }
}

#[test]
fn kinetic_energy_never_rises_with_a_rigid_payload() {
    let mut r = Robot::walker();
    r.payload = Some(Payload { mass: 30.0, inertia: 0.5, offset: [0.1, -0.05], mount: Mount::Fixed });
    check(r, Vector3::new(0.5, 0.2, 0.8), 3000);
}
