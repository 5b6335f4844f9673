//! Disturbance signals: bounded and held, filtered, decaying, steps, windows, frames.

use omr_core::nalgebra::Vector3;
use omr_sim::{Disturbance, DisturbanceKind, Envelope, Frame, Plant, PlantOptions, Robot};

fn plant_with(d: Disturbance) -> Plant {
    let opts = PlantOptions { disturbances: vec![d], friction: false, seed: 11, ..PlantOptions::default() };
    Plant::new(Robot::walker(), opts).unwrap()
}

fn dist(kind: DisturbanceKind) -> Disturbance {
    Disturbance { kind, start: 0.0, end: f64::INFINITY, envelope: Envelope::Constant, frame: Frame::Body }
}

fn series(p: &mut Plant, steps: usize) -> Vec<Vector3<f64>> {
    (0..steps)
        .map(|_| {
            p.step_torques(&[0.0; 4]).unwrap();
            p.state().disturbance
        })
        .collect()
}

#[test]
fn random_bounded_stays_in_bounds_and_is_held() {
    let bound = [20.0, 10.0, 3.0];
    let mut p = plant_with(dist(DisturbanceKind::RandomBounded { bound, hold: 0.05, filter: 0.0 }));
    let s = series(&mut p, 2000);
    for w in &s {
        for k in 0..3 {
            assert!(w[k].abs() <= bound[k]);
        }
    }
    // Held for 50 steps, then a new sample.
    for (k, w) in s.iter().enumerate() {
        if k % 50 != 0 {
            assert_eq!(*w, s[k - 1]);
        } else if k > 0 {
            assert_ne!(*w, s[k - 1]);
        }
    }
    // Uses the range: 40 samples, each axis reaches beyond half its bound.
    for k in 0..3 {
        assert!(s.iter().any(|w| w[k] > 0.5 * bound[k]) && s.iter().any(|w| w[k] < -0.5 * bound[k]));
    }
}

#[test]
fn filtered_random_is_smooth_and_bounded() {
    let bound = [20.0, 10.0, 3.0];
    let mut p = plant_with(dist(DisturbanceKind::RandomBounded { bound, hold: 0.05, filter: 0.1 }));
    let s = series(&mut p, 3000);
    let alpha = 1.0 - (-1e-3f64 / 0.1).exp();
    for k in 1..s.len() {
        for a in 0..3 {
            assert!(s[k][a].abs() <= bound[a]);
            // A first-order filter moves at most alpha * (2 bound) per step.
            assert!((s[k][a] - s[k - 1][a]).abs() <= alpha * 2.0 * bound[a] + 1e-12);
        }
    }
}

#[test]
fn decaying_disturbance_goes_to_zero_with_its_envelope() {
    let bound = [20.0, 20.0, 5.0];
    let mut d = dist(DisturbanceKind::RandomBounded { bound, hold: 0.02, filter: 0.0 });
    d.envelope = Envelope::Exponential { time_constant: 0.5 };
    let mut p = plant_with(d);
    let s = series(&mut p, 5000);
    for (k, w) in s.iter().enumerate() {
        let g = (-(k as f64 * 1e-3) / 0.5).exp();
        for a in 0..3 {
            assert!(w[a].abs() <= bound[a] * g * (1.0 + 1e-12));
        }
    }
    assert!(s[4999].norm() < 1e-3);
    assert!(s[0].norm() > 1.0);
}

#[test]
fn step_in_its_window_and_world_frame_rotates() {
    let mut d = dist(DisturbanceKind::Step { wrench: [10.0, 0.0, 1.0] });
    d.start = 0.1;
    d.end = 0.2;
    d.frame = Frame::World;
    let mut p = plant_with(d);
    p.reset(&Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2), &Vector3::zeros()).unwrap();
    let s = series(&mut p, 300);
    assert_eq!(s[99], Vector3::zeros());
    // World +x is body -y when the robot faces +y.
    assert!((s[100] - Vector3::new(0.0, -10.0, 1.0)).norm() < 1e-12, "{:?}", s[100]);
    // The moment turns the robot a little (7e-4 rad by 0.2 s): the body-frame force turns with it.
    assert!((s[199] - Vector3::new(0.0, -10.0, 1.0)).norm() < 2e-2);
    assert_eq!(s[200], Vector3::zeros());
}

#[test]
fn sine_has_its_amplitude_and_period() {
    let d = dist(DisturbanceKind::Sine { amplitude: [5.0, 0.0, 0.0], frequency: 2.0, phase: [0.0; 3] });
    let mut p = plant_with(d);
    let s = series(&mut p, 1000);
    assert!((s[125][0] - 5.0).abs() < 1e-9, "quarter period of 0.5 s: {}", s[125][0]);
    assert!(s[500][0].abs() < 1e-9);
}
