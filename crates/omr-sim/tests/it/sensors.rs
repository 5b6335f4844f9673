//! Sensors: noise statistics, encoder quantization, delay, NaN frames and dropouts.

use omr_core::nalgebra::Vector3;
use omr_sim::{Action, Event, FrameStatus, Plant, PlantOptions, Robot, SensorOptions, VelocitySource};

fn plant(sensors: SensorOptions) -> Plant {
    let opts = PlantOptions { sensors, ..PlantOptions::default() };
    let mut p = Plant::new(Robot::walker(), opts).unwrap();
    p.reset(&Vector3::zeros(), &Vector3::new(0.3, 0.1, 0.2)).unwrap();
    p
}

#[test]
fn perfect_sensors_report_the_truth() {
    let mut p = plant(SensorOptions::default());
    for _ in 0..50 {
        p.step_torques(&[1.0, 0.5, -0.5, 1.0]).unwrap();
        let (s, m) = (p.state(), p.measure());
        assert_eq!((m.q, m.v, m.t, m.step), (s.q, s.v, s.t, s.step));
        assert_eq!(m.status, FrameStatus::Fresh);
    }
}

#[test]
fn pose_noise_has_the_requested_spread() {
    let sd = [2e-3, 1e-3, 5e-3];
    let mut p = plant(SensorOptions { pose_noise: sd, ..SensorOptions::default() });
    let n = 4000;
    let mut sum = [0.0; 3];
    let mut sq = [0.0; 3];
    for _ in 0..n {
        p.step_torques(&[0.0; 4]).unwrap();
        let e = p.measure().q - p.state().q;
        for k in 0..3 {
            sum[k] += e[k];
            sq[k] += e[k] * e[k];
        }
    }
    for k in 0..3 {
        let mean = sum[k] / n as f64;
        let std = (sq[k] / n as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 4.0 * sd[k] / (n as f64).sqrt(), "axis {k}: mean {mean}");
        assert!((std / sd[k] - 1.0).abs() < 0.06, "axis {k}: std {std} vs {}", sd[k]);
    }
}

#[test]
fn encoders_quantize_the_wheel_speeds() {
    let counts = 1024;
    let mut p =
        plant(SensorOptions { encoder_counts: counts, velocity: VelocitySource::Encoders, ..Default::default() });
    let quantum = 2.0 * std::f64::consts::PI / counts as f64 / p.dt();
    let mut max_err: f64 = 0.0;
    for _ in 0..200 {
        p.step_torques(&[0.0; 4]).unwrap();
        let m = *p.measure();
        for i in 0..4 {
            // Whole counts per step.
            let c = m.wheel_speeds[i] / quantum;
            assert!((c - c.round()).abs() < 1e-6, "not a whole number of counts: {c}");
            max_err = max_err.max((m.wheel_speeds[i] - p.state().wheels[i].speed).abs());
        }
    }
    assert!(max_err > 0.0 && max_err < 1.01 * quantum, "error {max_err} vs one count per step {quantum}");
}

#[test]
fn delay_shifts_by_whole_steps() {
    let mut p = plant(SensorOptions { delay_steps: 5, ..SensorOptions::default() });
    let mut truth = vec![p.state().q];
    for k in 1..=40 {
        p.step_torques(&[2.0, 1.0, -1.0, 0.5]).unwrap();
        truth.push(p.state().q);
        let m = p.measure();
        let want = truth[k.max(5) - 5];
        assert_eq!(m.q, want, "step {k}");
        assert_eq!(m.step, (k.max(5) - 5) as u64);
    }
}

#[test]
fn nan_frames_and_dropouts_on_demand_and_by_event() {
    let events = vec![
        Event { at: 0.010, action: Action::SensorNan { frames: 3 } },
        Event { at: 0.020, action: Action::SensorDropout { frames: 4 } },
    ];
    let opts = PlantOptions { events, ..PlantOptions::default() };
    let mut p = Plant::new(Robot::walker(), opts).unwrap();
    p.reset(&Vector3::zeros(), &Vector3::new(0.3, 0.0, 0.0)).unwrap();
    let mut frames = Vec::new();
    for _ in 0..40 {
        p.step_torques(&[0.0; 4]).unwrap();
        frames.push(*p.measure());
    }
    // Step k (0-based) starts at t = k dt: the NaN event fires before step 10.
    for (k, m) in frames.iter().enumerate() {
        match k {
            10..=12 => assert!(m.status == FrameStatus::Nan && m.q.iter().all(|x| x.is_nan())),
            20..=23 => {
                assert_eq!(m.status, FrameStatus::Repeated);
                assert_eq!(m.q, frames[19].q, "a dropped frame repeats the last one");
            }
            _ => assert!(m.status == FrameStatus::Fresh && m.q.iter().all(|x| x.is_finite()), "frame {k}: {m:?}"),
        }
    }
    // And through the API.
    p.inject_sensor_dropout(2);
    let last = *p.measure();
    p.step_torques(&[0.0; 4]).unwrap();
    assert_eq!(p.measure().status, FrameStatus::Repeated);
    assert_eq!(p.measure().q, last.q);
    p.inject_sensor_nan(1);
    p.step_torques(&[0.0; 4]).unwrap();
    // The NaN request wins over the remaining dropout.
    assert_eq!(p.measure().status, FrameStatus::Nan);
}
