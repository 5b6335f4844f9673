//! The rapier world: the chassis body, the payload on its joint, the walls; the mass
//! matrix the traction solve predicts with, the load the wheels carry, and the friction
//! coefficient under each wheel.

use omr_core::nalgebra::Vector3;
use rapier2d_f64::prelude::{
    ColliderBuilder, FixedJointBuilder, GenericJoint, GenericJointBuilder, JointAxesMask, JointAxis, MassProperties,
    MotorModel, PhysicsWorld, Pose, RigidBodyBuilder, RigidBodyHandle, Rotation, Vector,
};
use serde::{Deserialize, Serialize};

use super::{Plant, PlantOptions};
use crate::robot::{GRAVITY, MAX_WHEELS, Mount, Payload, Robot};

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

impl Plant {
    pub(super) fn spawn_payload(&mut self, p: Payload) {
        let ch = &self.world.bodies[self.chassis];
        let (pos, rot, lv, av) = (ch.translation(), *ch.rotation(), ch.linvel(), ch.angvel());
        let r = rot.transform_vector(Vector::new(p.offset[0], p.offset[1]));
        let body = RigidBodyBuilder::dynamic()
            .pose(Pose::new(pos + r, rot.angle()))
            .linvel(lv + Vector::new(-av * r.y, av * r.x))
            .angvel(av)
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(Vector::ZERO, p.mass, p.inertia));
        let h = self.world.insert_body(body);
        let anchor = Vector::new(p.offset[0], p.offset[1]);
        let joint: GenericJoint = match p.mount {
            Mount::Fixed => FixedJointBuilder::new()
                .local_anchor1(anchor)
                .local_anchor2(Vector::ZERO)
                .contacts_enabled(false)
                .into(),
            Mount::Spring { stiffness, damping } => {
                let mut j = GenericJointBuilder::new(JointAxesMask::empty())
                    .local_anchor1(anchor)
                    .local_anchor2(Vector::ZERO)
                    .contacts_enabled(false);
                for (k, axis) in [JointAxis::LinX, JointAxis::LinY, JointAxis::AngX].into_iter().enumerate() {
                    j = j.motor_model(axis, MotorModel::ForceBased).motor_position(axis, 0.0, stiffness[k], damping[k]);
                }
                j.build()
            }
        };
        self.world.insert_impulse_joint(self.chassis, h, joint);
        self.payload = Some(PayloadBody { body: h, params: p });
    }

    /// Weight and centre of mass (chassis frame) carried by the wheels, and the payload's
    /// current offset.
    pub(super) fn load(&self) -> (f64, [f64; 2]) {
        let m = self.robot.mass;
        match self.payload {
            None => (m * GRAVITY, [0.0, 0.0]),
            Some(p) => {
                let o = self.payload_offset(p.body);
                let mt = m + p.params.mass;
                (mt * GRAVITY, [p.params.mass * o[0] / mt, p.params.mass * o[1] / mt])
            }
        }
    }

    pub(super) fn payload_offset(&self, h: RigidBodyHandle) -> [f64; 2] {
        let ch = &self.world.bodies[self.chassis];
        let d = self.world.bodies[h].translation() - ch.translation();
        let l = ch.rotation().inverse_transform_vector(d);
        [l.x, l.y]
    }

    /// The friction coefficient under each wheel now.
    pub(super) fn wheel_mu(&self, pos: Vector, rot: Rotation) -> [f64; MAX_WHEELS] {
        let mut mu = [0.0; MAX_WHEELS];
        for i in 0..self.layout.n {
            let p = self.layout.pos[i];
            let pw = pos + rot.transform_vector(Vector::new(p[0], p[1]));
            mu[i] = crate::terrain::mu_at(&self.floor, self.ground.mu, [pw.x, pw.y]);
        }
        mu
    }
}
