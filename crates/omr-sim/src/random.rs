//! The seeded random streams omr-sim draws its disturbances and sensor noise from, for code
//! outside the simulator that must draw the same way (omr-lab's Monte Carlo samples): one
//! generator per `(seed, stream)` pair, independent of every other pair.

pub use rand_xoshiro::Xoshiro256PlusPlus;

/// An independent generator for `stream` under `seed` (the one the simulator's disturbances
/// and sensors use for their own streams).
pub fn stream_rng(seed: u64, stream: u64) -> Xoshiro256PlusPlus {
    crate::disturbance::stream_rng(seed, stream)
}

/// Uniform in `[0, 1)` from 53 random bits of `rng`.
#[inline]
pub fn uniform(rng: &mut Xoshiro256PlusPlus) -> f64 {
    crate::disturbance::uniform(rng)
}
