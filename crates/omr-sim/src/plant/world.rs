//! The plant's reads and writes of its rapier world: the payload put on its joint, the load
//! the wheels carry, the payload's offset, and the friction coefficient under each wheel.

use rapier2d_f64::prelude::{
    FixedJointBuilder, GenericJoint, GenericJointBuilder, JointAxesMask, JointAxis, MassProperties, MotorModel, Pose,
    RigidBodyBuilder, RigidBodyHandle, Rotation, Vector,
};

use super::Plant;
use super::body::PayloadBody;
use crate::robot::{GRAVITY, MAX_WHEELS, Mount, Payload};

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

    /// Weight and center of mass (chassis frame) carried by the wheels, and the payload's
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
