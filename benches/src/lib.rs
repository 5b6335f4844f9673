//! Shared inputs of the benchmarks in `benches/` and `examples/`.

use std::f64::consts::PI;

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Input, Real};
use omr_sim::rapier2d_f64::prelude::*;

/// Inputs in the ring of [`ring`].
pub const RING: usize = 64;
/// Control period of the step benchmarks, s.
pub const DT: f64 = 1e-3;

/// 64 inputs spread over one period of the paper's reference (eq. 35: `x = sin(2 pi t /
/// 100)`, `y = 2 sin(2 pi t / 100)`, heading 0) with deterministic, irregular tracking errors
/// of a few cm, mm/s and mrad, so branches and exponentials see varying, realistic data.
pub fn ring<T: Real>() -> Vec<Input<T>> {
    let w = 2.0 * PI / 100.0;
    (0..RING)
        .map(|i| {
            let t = i as f64 * 100.0 / RING as f64;
            let (s, c) = (w * t).sin_cos();
            let q_d = [s, 2.0 * s, 0.0];
            let dq_d = [w * c, 2.0 * w * c, 0.0];
            let ddq_d = [-w * w * s, -2.0 * w * w * s, 0.0];
            let a = (i as f64 * 0.7).sin();
            let b = (i as f64 * 1.3).cos();
            let q = [q_d[0] - 0.02 * a, q_d[1] + 0.03 * b, 0.01 * (a - b)];
            let (sp, cp) = q[2].sin_cos();
            // Measured world velocity near the reference, expressed in the body frame.
            let vw = [dq_d[0] + 0.01 * b, dq_d[1] - 0.015 * a];
            let v = [cp * vw[0] + sp * vw[1], cp * vw[1] - sp * vw[0], 0.005 * a * b];
            let v3 = |x: [f64; 3]| Vector3::new(T::of(x[0]), T::of(x[1]), T::of(x[2]));
            Input { q: v3(q), v: v3(v), q_d: v3(q_d), dq_d: v3(dq_d), ddq_d: v3(ddq_d) }
        })
        .collect()
}

/// `Config::paper()` (seed 7) with the weights warmed up over 1000 steps of [`ring`], so
/// the update works on non-trivial values.
pub fn warmed<T: Real, const K: usize>() -> Controller<T, K> {
    let mut cfg = Config::<T>::paper();
    cfg.seed = 7;
    let mut c = Controller::<T, K>::new(cfg).expect("valid config");
    let inputs = ring::<T>();
    for k in 0..1000 {
        c.step(&inputs[k % RING], T::of(DT));
    }
    c
}

/// The magnitudes the hidden layer sees, `-||x - c||^2 / 2` over a few units: the
/// arguments of the "exp floor" (25 scalar `exp` calls of std).
pub fn exp_arguments<T: Real>() -> [T; 25] {
    core::array::from_fn(|i| T::of(-0.1 - 0.37 * i as f64))
}

/// rapier2d-f64 alone, as any planar rigid-body simulation would use it: one dynamic body
/// (90 kg, 7 kg m^2, never sleeping) with a massless cuboid collider, no gravity, dt = 1 ms,
/// one solver iteration. The floor of what a plant step can cost (benches `sim_step` and
/// `closed_loop`).
pub fn bare_world() -> (PhysicsWorld, RigidBodyHandle) {
    let mut w = PhysicsWorld { gravity: Vector::ZERO, ..Default::default() };
    w.integration_parameters.dt = 1e-3;
    w.integration_parameters.num_solver_iterations = 1;
    let rb = RigidBodyBuilder::dynamic().can_sleep(false).additional_mass_properties(MassProperties::new(
        Vector::ZERO,
        90.0,
        7.0,
    ));
    let (h, _) = w.insert(rb, ColliderBuilder::cuboid(0.35, 0.3).density(0.0));
    (w, h)
}

/// Step `k` of the world of [`bare_world`]: a force varying with `k` (so nothing is
/// constant-folded) applied off the center, then one rapier step; returns the body's velocity.
pub fn bare_step(w: &mut PhysicsWorld, h: RigidBodyHandle, k: u32) -> Vector {
    let s = (k % 1000) as f64 * 1e-3;
    let body = &mut w.bodies[h];
    body.reset_forces(false);
    body.reset_torques(false);
    body.add_force_at_point(Vector::new(std::hint::black_box(1.0 - s), 0.5), Vector::new(0.2, 0.1), true);
    w.step();
    w.bodies[h].linvel()
}
