//! `Plant::from_snapshot` accepted single-byte corruptions of a snapshot whose rapier world then panicked on the first step (negative AABBs in parry, island and arena indices in rapier): they are refused now, and no corruption makes loading or stepping panic.

use omr_core::nalgebra::Vector3;
use omr_sim::{Plant, PlantOptions, Robot, SimError};
use std::panic::{AssertUnwindSafe, catch_unwind};

#[test]
fn no_single_byte_corruption_panics_on_load_or_step() {
    let mut p = Plant::new(Robot::walker(), PlantOptions::default()).unwrap();
    let tau = Vector3::new(50.0, 10.0, 1.0);
    for _ in 0..50 {
        p.step_wrench(&tau).unwrap();
    }
    let good = p.snapshot();
    // Panics are caught inside the plant now; keep the test's output readable.
    std::panic::set_hook(Box::new(|_| {}));
    let (mut panics, mut trial_refusals, mut accepted) = (0, 0, 0);
    for i in 4..good.len() {
        for delta in [0x01u8, 0x80, 0x5b] {
            let mut v = good.clone();
            v[i] = v[i].wrapping_add(delta);
            match catch_unwind(AssertUnwindSafe(|| Plant::from_snapshot(&v))) {
                Err(_) => panics += 1,
                Ok(Err(SimError::Snapshot { reason: m, .. })) => {
                    trial_refusals += usize::from(m.contains("trial step"))
                }
                // The robot or options validated again and refused: a clean error too.
                Ok(Err(_)) => {}
                Ok(Ok(mut q)) => {
                    accepted += 1;
                    let stepped = catch_unwind(AssertUnwindSafe(|| {
                        for _ in 0..20 {
                            let _ = q.step_wrench(&tau);
                        }
                    }));
                    panics += usize::from(stepped.is_err());
                }
            }
        }
    }
    let _ = std::panic::take_hook();
    assert_eq!(panics, 0, "loads or steps that panicked ({accepted} corruptions accepted)");
    // The old code accepted these (45 of them with this plant when the test was written).
    assert!(trial_refusals > 0);
    // The good snapshot still loads and continues as the original.
    let mut b = Plant::from_snapshot(&good).unwrap();
    for _ in 0..100 {
        p.step_wrench(&tau).unwrap();
        b.step_wrench(&tau).unwrap();
    }
    assert_eq!(p.state(), b.state());
}
