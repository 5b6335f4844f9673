//! The bodies of the fuzz targets, shared by `fuzz_targets/*.rs` (see `README.md`).
//!
//! - [`load::run`]: arbitrary bytes (raw, or a patch of a valid saved state, with or
//!   without a recomputed CRC) into `Controller::<f32 | f64, 25>::load`. Never panics;
//!   a refused load leaves the state bit-identical (saved bytes, `phi`, `||W||`, the next
//!   step's output); an accepted one saves back to exactly the same bytes, is finite and
//!   within `w_max`, and steps finite.
//! - [`step_sequence::run`]: a config tweak and a sequence of inputs and `dt` (NaN,
//!   infinities, huge and tiny values included) with resets and save/load round trips.
//!   `step` never panics, every output is finite, `||W||_F <= w_max` (an exact norm
//!   computed here), a refused step changes nothing, every state the controller reaches
//!   saves and loads back, and the loaded copy steps bit-identically (dormancy included).

use omr_core::{Output, Real};
/// Shared with omr-core's tests: the re-sealing CRC, the exact norm, bit snapshots.
pub use omr_testkit::{fix_crc, frobenius, output_bits, snapshot};

/// Every vector of an output is finite, and so is `w_norm`.
pub fn check_output<T: Real>(o: &Output<T>, what: &dyn Fn() -> String) {
    assert!(omr_testkit::all_finite(o), "{}: output not finite: {o:?}", what());
}

/// Deterministic inputs for building the templates.
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

pub mod load;
pub mod step_sequence;
