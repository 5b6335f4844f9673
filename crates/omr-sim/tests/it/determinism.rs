//! Same seed: bit-identical trajectory (two plants, and one plant after `reset`).
//! Different seeds: different disturbances and sensor noise.

use omr_core::nalgebra::Vector3;
use omr_sim::{Disturbance, DisturbanceKind, Envelope, Plant, PlantOptions, Robot, SensorOptions, VelocitySource};

fn options(seed: u64) -> PlantOptions {
    PlantOptions {
        seed,
        disturbances: vec![
            Disturbance {
                kind: DisturbanceKind::RandomBounded { bound: [20.0, 20.0, 5.0], hold: 0.05, filter: 0.02 },
                start: 0.0,
                end: f64::INFINITY,
                envelope: Envelope::Constant,
                frame: Default::default(),
            },
            Disturbance {
                kind: DisturbanceKind::RandomBounded { bound: [10.0, 5.0, 2.0], hold: 0.01, filter: 0.0 },
                start: 0.2,
                end: f64::INFINITY,
                envelope: Envelope::Exponential { time_constant: 0.5 },
                frame: Default::default(),
            },
        ],
        sensors: SensorOptions {
            pose_noise: [1e-3, 1e-3, 1e-3],
            encoder_counts: 4096,
            velocity: VelocitySource::Encoders,
            delay_steps: 3,
            ..SensorOptions::default()
        },
        ..PlantOptions::default()
    }
}

/// Every step: bits of q, v, wheel speeds, the disturbance and the measurement.
fn trace(plant: &mut Plant, steps: usize) -> Vec<u64> {
    let mut out = Vec::new();
    for k in 0..steps {
        let t = k as f64 * plant.dt();
        let tau = Vector3::new(30.0 * (2.0 * t).sin(), 20.0 * (3.0 * t).cos(), 4.0 * t.sin());
        plant.step_wrench(&tau).unwrap();
        let s = plant.state();
        let m = plant.measure();
        let vals = s.q.iter().chain(s.v.iter()).chain(s.disturbance.iter()).chain(m.q.iter()).chain(m.v.iter());
        out.extend(vals.map(|x| x.to_bits()));
        out.extend(s.wheels().iter().map(|w| w.speed.to_bits()));
    }
    out
}

#[test]
fn same_seed_is_bit_identical() {
    let mut a = Plant::new(Robot::walker(), options(7)).unwrap();
    let mut b = Plant::new(Robot::walker(), options(7)).unwrap();
    let ta = trace(&mut a, 1500);
    assert_eq!(ta, trace(&mut b, 1500));
    // And again after a reset (rapier world rebuilt, streams re-seeded).
    a.reset(&Vector3::zeros(), &Vector3::zeros()).unwrap();
    assert_eq!(ta, trace(&mut a, 1500));
}

#[test]
fn different_seeds_give_different_disturbances_and_noise() {
    let mut a = Plant::new(Robot::walker(), options(1)).unwrap();
    let mut b = Plant::new(Robot::walker(), options(2)).unwrap();
    let mut same_d = 0;
    let mut same_m = 0;
    for _ in 0..500 {
        a.step_torques(&[0.0; 4]).unwrap();
        b.step_torques(&[0.0; 4]).unwrap();
        same_d += (a.state().disturbance == b.state().disturbance) as usize;
        same_m += (a.measure().q == b.measure().q) as usize;
    }
    assert_eq!(same_d, 0, "disturbances coincided in {same_d} steps");
    assert_eq!(same_m, 0, "pose noise coincided in {same_m} steps");
    assert_ne!(a.state().q, b.state().q);
}
