//! The rapier world a plant is built on: the chassis body at a pose, the walls; the payload's
//! body; and the mass matrix the traction solve predicts with. Functions of the robot and
//! the options alone.

use omr_core::nalgebra::Vector3;
use rapier2d_f64::prelude::{
    ColliderBuilder, MassProperties, PhysicsWorld, Pose, RigidBodyBuilder, RigidBodyHandle, Vector,
};
use serde::{Deserialize, Serialize};

use super::options::PlantOptions;
use crate::robot::{Mount, Payload, Robot};

/// The payload's body and what it was built from.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub(super) struct PayloadBody {
    pub body: RigidBodyHandle,
    pub params: Payload,
}

/// A world with the chassis at pose `q` (world frame) moving with body velocity `v`, and
/// the walls of `opts`; returns it and the chassis' handle.
pub(super) fn build(
    robot: &Robot,
    opts: &PlantOptions,
    q: &Vector3<f64>,
    v: &Vector3<f64>,
) -> (PhysicsWorld, RigidBodyHandle) {
    let mut world = PhysicsWorld { gravity: Vector::ZERO, ..Default::default() };
    world.integration_parameters.dt = opts.dt;
    world.integration_parameters.num_solver_iterations = opts.substeps;
    let (s, c) = q[2].sin_cos();
    let linvel = Vector::new(c * v[0] - s * v[1], s * v[0] + c * v[1]);
    let body = RigidBodyBuilder::dynamic()
        .pose(Pose::new(Vector::new(q[0], q[1]), q[2]))
        .linvel(linvel)
        .angvel(v[2])
        .can_sleep(false)
        .additional_mass_properties(MassProperties::new(Vector::ZERO, robot.mass, robot.inertia));
    let [hx, hy] = robot.footprint;
    let collider = ColliderBuilder::cuboid(hx, hy).density(0.0).friction(0.3).restitution(0.0);
    let (chassis, _) = world.insert(body, collider);
    for wall in &opts.walls {
        let b = RigidBodyBuilder::fixed().pose(Pose::new(Vector::new(wall.center[0], wall.center[1]), wall.angle));
        world.insert(b, ColliderBuilder::cuboid(wall.half_extents[0], wall.half_extents[1]).friction(0.3));
    }
    (world, chassis)
}

/// The mass matrix the traction solve predicts with (chassis frame): the chassis, plus
/// a rigidly mounted payload at its offset (a swaying one is left to the joint).
pub(super) fn mass_matrix(robot: &Robot, payload: Option<&PayloadBody>) -> [[f64; 3]; 3] {
    let (m, i) = (robot.mass, robot.inertia);
    let mut mm = [[m, 0.0, 0.0], [0.0, m, 0.0], [0.0, 0.0, i]];
    if let Some(PayloadBody { params: p, .. }) = payload {
        if p.mount == Mount::Fixed {
            let ([cx, cy], mp) = (p.offset, p.mass);
            mm[0][0] += mp;
            mm[1][1] += mp;
            mm[0][2] -= mp * cy;
            mm[2][0] -= mp * cy;
            mm[1][2] += mp * cx;
            mm[2][1] += mp * cx;
            mm[2][2] += p.inertia + mp * (cx * cx + cy * cy);
        }
    }
    mm
}
