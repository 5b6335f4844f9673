//! `rbf-paper`: the paper's plain law, omr-core's `Config::paper()` with 25 neurons: fixed
//! neurons (no dormancy), no pre-training (seeded random centers in `[-1, 1]^12`, widths 1,
//! zero weights), no PD assist, no leak toward a prior, raw inputs (scale 1, the paper's
//! `f(dv_r, v_r, v, q)`) unless the scenario sets a scale.

use omr_core::Config;

use super::common::{Command, Context, Controller};
use super::error::BuildError;
use super::rbf::{NEURONS, input_scale, step_core};
use super::settings::configure;
use crate::reference::ReferenceSample;
use crate::sensors::Measurement;

type Net = omr_core::Controller<f64, NEURONS>;

/// The paper's plain RBF law.
#[derive(Clone, Debug)]
pub struct RbfPaper {
    ctrl: Net,
    initial: Net,
}

impl RbfPaper {
    /// `Config::paper()` with the scenario's overrides.
    pub fn new(ctx: &Context<'_>) -> Result<Self, BuildError> {
        let mut config = configure(Config::paper(), ctx.settings)?;
        config.input_scale = input_scale(ctx.settings, false);
        let ctrl =
            Net::new(config).map_err(|e| BuildError::invalid(format!("controller.{}", e.field()), e.to_string()))?;
        Ok(Self { initial: ctrl.clone(), ctrl })
    }
}

impl Controller for RbfPaper {
    fn name(&self) -> &'static str {
        "rbf-paper"
    }

    fn reset(&mut self) {
        self.ctrl = self.initial.clone();
    }

    fn step(&mut self, meas: &Measurement, reference: &ReferenceSample, dt: f64) -> Command {
        step_core(&mut self.ctrl, meas, reference, dt)
    }

    fn neurons(&self) -> usize {
        NEURONS
    }
}
