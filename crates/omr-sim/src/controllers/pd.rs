//! `pd`: the feedback part of the RBF law alone, `tau = J^T Kd s` with `s = de + lambda e`,
//! the same `Kd` and `lambda` as the RBF controllers (scenario overrides included); no
//! network, no robust term, no model.

use omr_core::Config;
use omr_core::nalgebra::Vector3;

use super::common::{Command, Context, Controller, Terms, tracking};
use super::error::BuildError;
use super::settings::configure;
use crate::reference::ReferenceSample;
use crate::sensors::Measurement;

/// The PD baseline.
#[derive(Clone, Debug)]
pub struct Pd {
    kd: Vector3<f64>,
    lam: Vector3<f64>,
}

impl Pd {
    /// `Kd` and `lambda` of `Config::paper()` with the scenario's overrides.
    pub fn new(ctx: &Context<'_>) -> Result<Self, BuildError> {
        let c = configure(Config::paper(), ctx.settings)?;
        Ok(Self { kd: c.kd, lam: c.lam })
    }
}

impl Controller for Pd {
    fn name(&self) -> &'static str {
        "pd"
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
        let feedback = rot.to_body(&self.kd.component_mul(&tr.s));
        Command {
            tau: feedback,
            terms: Terms { feedback: feedback.into(), s: tr.s.into(), ..Terms::default() },
            ..Command::default()
        }
    }
}
