//! Per-step fault and limit flags.

bitflags::bitflags! {
    /// What went wrong, or was limited, during one [`step`](crate::Controller::step).
    ///
    /// Flags combine. Any flag in [`Faults::REJECTING`] comes with [`Faults::REJECTED`]:
    /// the step output is a zero wrench and the controller state is bit-identical to what
    /// it was before the call.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
    pub struct Faults: u16 {
        /// The step was refused: zero wrench, state unchanged.
        const REJECTED = 1 << 0;
        /// Some entry of the input is NaN or infinite.
        const INPUT_NOT_FINITE = 1 << 1;
        /// `dt` is NaN or infinite.
        const DT_NOT_FINITE = 1 << 2;
        /// `dt <= 0`.
        const DT_NOT_POSITIVE = 1 << 3;
        /// `dt > dt_max`: clamped to `dt_max` under `DtPolicy::Clamp`, refused under
        /// `DtPolicy::Refuse`.
        const DT_ABOVE_MAX = 1 << 4;
        /// The input is finite but so large that an intermediate would overflow.
        const OUT_OF_RANGE = 1 << 5;
        /// The wrench was computed, but the weight update was skipped because it could
        /// have overflowed (only possible with enormous gains, weights or errors).
        const ADAPTATION_HELD = 1 << 6;
        /// `||W||_F` exceeded `w_max` after the update and was scaled back (step 13).
        /// Informational: the step ran normally.
        const WEIGHT_BOUND = 1 << 7;
        /// The divergence monitor tripped: the online network was reset to the prior at
        /// the end of this step. Informational: this step's wrench was computed normally.
        const PRIOR_RESET = 1 << 8;
        /// [`Controller::step_with_wheels`](crate::Controller::step_with_wheels): the wheel
        /// allocation of this step's wrench saturated and was scaled down. Informational.
        const SATURATED = 1 << 9;
        /// The learning term of at least one output was held because the previous step's
        /// wheels saturated in the direction it would push (anti-windup).
        const ANTI_WINDUP = 1 << 10;
    }
}

impl Faults {
    /// The flags that make a step refuse to act.
    pub const REJECTING: Faults = Faults::INPUT_NOT_FINITE
        .union(Faults::DT_NOT_FINITE)
        .union(Faults::DT_NOT_POSITIVE)
        .union(Faults::OUT_OF_RANGE);

    /// True when the step was refused (zero wrench, state unchanged).
    pub fn is_rejected(self) -> bool {
        self.contains(Faults::REJECTED)
    }
}
