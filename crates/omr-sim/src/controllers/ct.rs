//! `ct`: computed torque with the true nominal model, the oracle bound.
//!
//! `tau = M dv_r + C(v) v_r + F(v_r) + J^T Kd s` (Slotine and Li's form), with `M`, `C` and
//! the losses `F` of [`crate::model::RigidModel`] for the plant's true mass, inertia (wheels
//! included) and wheel-ground losses (viscous and Coulomb), and the same `Kd` and `lambda`
//! as the other controllers. With `C` skew-symmetric and `F` monotone, the error dynamics
//! `M ds_b + C(v) s_b + (F(v_r) - F(v)) = -J^T Kd s + (disturbance)` are passive: what is
//! left is the disturbance, the traction limit and what the scenario changes mid-run (a
//! dropped payload, a failed wheel, a floor patch: the model is the robot at the start).

use omr_core::Config;
use omr_core::nalgebra::Vector3;

use super::common::{Command, Context, Controller, Terms, nominal, tracking};
use super::error::BuildError;
use super::settings::configure;
use crate::model::RigidModel;
use crate::reference::ReferenceSample;
use crate::sensors::Measurement;

/// The computed-torque oracle.
#[derive(Clone, Debug)]
pub struct ComputedTorque {
    kd: Vector3<f64>,
    lam: Vector3<f64>,
    model: RigidModel,
}

impl ComputedTorque {
    /// The robot's model, `Kd` and `lambda` of `Config::paper()` with the scenario's overrides.
    pub fn new(ctx: &Context<'_>) -> Result<Self, BuildError> {
        let c = configure(Config::paper(), ctx.settings)?;
        Ok(Self { kd: c.kd, lam: c.lam, model: nominal(ctx)? })
    }
}

impl Controller for ComputedTorque {
    fn name(&self) -> &'static str {
        "ct"
    }

    fn reset(&mut self) {}

    fn step(&mut self, meas: &Measurement, reference: &ReferenceSample, _dt: f64) -> Command {
        let Some((tr, rot)) = tracking(&meas.q, &meas.v, reference, &self.lam) else {
            return Command {
                tau: Vector3::zeros(),
                terms: Terms { rejected: true, ..Terms::default() },
                ..Command::default()
            };
        };
        // `dv_r` in closed form, `J^T ddq_r - w [-v_r,y, v_r,x, 0]` (`J^T dJ = w S`): the
        // same quantity as step 5's `tr.dv_r`, rounded differently in the last bits. This
        // baseline has always used it, and its seeded results (docs/results.md) stay
        // bit for bit with it.
        let w = meas.v[2];
        let dv_r = rot.to_body(&tr.ddq_r) - Vector3::new(-w * tr.v_r[1], w * tr.v_r[0], 0.0);
        let m = &self.model;
        let model = m.mass_matrix * dv_r + m.coriolis(&meas.v, &tr.v_r) + m.friction(&tr.v_r);
        let feedback = rot.to_body(&self.kd.component_mul(&tr.s));
        Command {
            tau: model + feedback,
            terms: Terms { feedback: feedback.into(), model: model.into(), s: tr.s.into(), ..Terms::default() },
            ..Command::default()
        }
    }
}
