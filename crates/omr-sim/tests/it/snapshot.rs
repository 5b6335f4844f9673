//! `Plant::snapshot` / `Plant::from_snapshot`: a plant restored mid-run continues bit for bit
//! as the original does (rapier world with a swaying payload in contact with a wall, random
//! disturbances, noisy delayed sensors, a wheel fault and a floor patch from events), and
//! bytes that are not a snapshot are refused without a panic.

use omr_core::nalgebra::Vector3;
use omr_sim::{
    Action, Disturbance, DisturbanceKind, Envelope, Event, FloorRegion, Frame, Mount, Payload, Plant, PlantOptions,
    Robot, SensorOptions, SimError, Wall, WheelFault,
};

fn busy_plant() -> Plant {
    let mut robot = Robot::walker();
    robot.payload = Some(Payload {
        mass: 20.0,
        inertia: 0.2,
        offset: [0.1, 0.0],
        mount: Mount::Spring { stiffness: [3000.0; 3], damping: [50.0; 3] },
    });
    let opts = PlantOptions {
        seed: 11,
        disturbances: vec![Disturbance {
            kind: DisturbanceKind::RandomBounded { bound: [10.0, 10.0, 2.0], hold: 0.01, filter: 0.05 },
            start: 0.0,
            end: f64::INFINITY,
            envelope: Envelope::Constant,
            frame: Frame::Body,
        }],
        sensors: SensorOptions { pose_noise: [1e-3; 3], encoder_counts: 2048, delay_steps: 4, ..Default::default() },
        // The chassis reaches the wall (face at 0.55 m, chassis half length 0.35 m) in the run.
        walls: vec![Wall { center: [0.6, 0.0], half_extents: [0.05, 2.0], angle: 0.0 }],
        events: vec![
            Event {
                at: 0.3,
                action: Action::WheelFault { wheel: 1, fault: WheelFault::ZeroTorque, detected_after: Some(0.02) },
            },
            Event {
                at: 0.6,
                action: Action::FloorPatch {
                    region: FloorRegion { min: [-1.0, -1.0], max: [1.0, 1.0], mu_scale: 0.3 },
                },
            },
        ],
        ..PlantOptions::default()
    };
    Plant::new(robot, opts).unwrap()
}

/// Bits of everything observable after each of `steps` steps of a fixed wrench schedule
/// starting at step `from`.
fn trace(p: &mut Plant, from: usize, steps: usize) -> Vec<u64> {
    let mut out = Vec::new();
    for k in from..from + steps {
        let t = k as f64 * p.dt();
        let tau = Vector3::new(120.0 + 30.0 * (2.0 * t).sin(), 20.0 * (3.0 * t).cos(), 4.0 * t.sin());
        p.step_wrench(&tau).unwrap();
        let s = p.state();
        let m = p.measure();
        let vals = s.q.iter().chain(s.v.iter()).chain(s.disturbance.iter()).chain(s.wheel_wrench.iter());
        out.extend(vals.chain(m.q.iter()).chain(m.v.iter()).map(|x| x.to_bits()));
        for w in s.wheels() {
            out.extend([w.speed, w.torque, w.slip, w.normal, w.mu, w.force].map(f64::to_bits));
        }
        if let Some(pl) = &s.payload {
            out.extend(pl.q.iter().map(|x| x.to_bits()));
        }
        out.push(p.kinetic_energy().to_bits());
    }
    out
}

#[test]
fn restored_plant_continues_bit_for_bit() {
    let mut a = busy_plant();
    trace(&mut a, 0, 700); // past both events
    let bytes = a.snapshot();
    let mut b = Plant::from_snapshot(&bytes).unwrap();
    assert_eq!(b.state(), a.state());
    let ta = trace(&mut a, 700, 800);
    assert_eq!(ta, trace(&mut b, 700, 800));
    // The run did reach the wall: the chassis stopped at its face.
    assert!(a.state().q[0] < 0.55 - 0.35 + 0.01, "x = {}", a.state().q[0]);
    // A snapshot of the restored plant is the same bytes as one of the original.
    assert_eq!(a.snapshot(), b.snapshot());
}

#[test]
fn a_fresh_plant_restored_runs_like_a_new_one() {
    let mut a = busy_plant();
    let mut b = Plant::from_snapshot(&busy_plant().snapshot()).unwrap();
    assert_eq!(trace(&mut a, 0, 400), trace(&mut b, 0, 400));
    // And reset works on a restored plant (world rebuilt, streams re-seeded).
    b.reset(&Vector3::zeros(), &Vector3::zeros()).unwrap();
    let mut c = busy_plant();
    assert_eq!(trace(&mut b, 0, 300), trace(&mut c, 0, 300));
}

#[test]
fn bad_bytes_are_refused() {
    let good = busy_plant().snapshot();
    let refused = |b: &[u8]| matches!(Plant::from_snapshot(b), Err(SimError::Snapshot { .. }));
    assert!(refused(&[]));
    assert!(refused(&good[..3]));
    assert!(refused(&good[..good.len() / 2]), "truncated");
    let mut v = good.clone();
    v[0] ^= 0xff;
    assert!(refused(&v), "other version");
    assert!(refused(&[1, 0, 0, 0, 0xa0]), "an empty CBOR map");
    // Single-byte corruptions are refused or decode without a panic (and stepping what
    // decodes does not panic either: tests/regression_snapshot_panic.rs).
    for i in (4..good.len()).step_by(97) {
        let mut v = good.clone();
        v[i] = v[i].wrapping_add(0x5b);
        let _ = Plant::from_snapshot(&v);
    }
}
