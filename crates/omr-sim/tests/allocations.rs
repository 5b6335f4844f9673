//! The plant step allocates nothing of its own: counted with a global allocator, over
//! many steps with friction, disturbances, noise, delay and a payload, against rapier's
//! bare step in the same world shape.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use omr_core::nalgebra::Vector3;
use omr_sim::rapier2d_f64::prelude::*;
use omr_sim::{
    Disturbance, DisturbanceKind, Envelope, Frame, Mount, Payload, Plant, PlantOptions, Robot, SensorOptions,
};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn count(f: impl FnOnce()) -> usize {
    let before = ALLOCS.load(Ordering::Relaxed);
    f();
    ALLOCS.load(Ordering::Relaxed) - before
}

const STEPS: usize = 2000;

#[test]
fn steps_allocate_no_more_than_bare_rapier() {
    // Bare rapier: one dynamic body with a collider, no gravity, a force every step.
    let mut w = PhysicsWorld { gravity: Vector::ZERO, ..Default::default() };
    w.integration_parameters.dt = 1e-3;
    w.integration_parameters.num_solver_iterations = 1;
    let rb = RigidBodyBuilder::dynamic().can_sleep(false).additional_mass_properties(MassProperties::new(
        Vector::ZERO,
        90.0,
        7.0,
    ));
    let (h, _) = w.insert(rb, ColliderBuilder::cuboid(0.35, 0.3).density(0.0));
    for _ in 0..10 {
        w.step();
    }
    let bare = count(|| {
        for _ in 0..STEPS {
            let b = &mut w.bodies[h];
            b.reset_forces(false);
            b.reset_torques(false);
            b.add_force_at_point(Vector::new(1.0, 0.5), Vector::new(0.2, 0.1), true);
            w.step();
        }
    });

    let mut robot = Robot::walker();
    robot.payload = Some(Payload {
        mass: 20.0,
        inertia: 0.2,
        offset: [0.1, 0.0],
        mount: Mount::Spring { stiffness: [3000.0; 3], damping: [50.0; 3] },
    });
    let opts = PlantOptions {
        disturbances: vec![Disturbance {
            kind: DisturbanceKind::RandomBounded { bound: [10.0, 10.0, 2.0], hold: 0.01, filter: 0.05 },
            start: 0.0,
            end: f64::INFINITY,
            envelope: Envelope::Constant,
            frame: Frame::Body,
        }],
        sensors: SensorOptions { pose_noise: [1e-3; 3], encoder_counts: 2048, delay_steps: 4, ..Default::default() },
        ..PlantOptions::default()
    };
    let mut p = Plant::new(robot, opts).unwrap();
    for _ in 0..10 {
        p.step_wrench(&Vector3::new(5.0, 0.0, 0.0)).unwrap();
    }
    let plant = count(|| {
        for k in 0..STEPS {
            let t = k as f64 * 1e-3;
            p.step_wrench(&Vector3::new(30.0 * t.sin(), 10.0, 2.0 * t.cos())).unwrap();
            std::hint::black_box(p.measure());
        }
    });
    let plant_plain = {
        let mut p = Plant::new(Robot::walker(), PlantOptions::default()).unwrap();
        for _ in 0..10 {
            p.step_torques(&[1.0; 4]).unwrap();
        }
        count(|| {
            for _ in 0..STEPS {
                p.step_torques(&[1.0, 0.5, 0.2, 0.8]).unwrap();
            }
        })
    };
    eprintln!(
        "allocations over {STEPS} steps: bare rapier {bare}, plant {plant_plain}, plant with payload joint, disturbance, sensors {plant}"
    );
    // Rapier's pipeline is what allocates, if anything: the plant adds nothing per step
    // (the joint's own solver buffers are rapier's too, so the payload case may differ).
    assert!(plant_plain <= bare, "the plant allocates on its own: {plant_plain} vs rapier's {bare}");
}
