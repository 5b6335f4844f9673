//! Arbitrary bytes into `Controller::<f32 | f64, 25>::load`: see `omr_fuzz::load`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| omr_fuzz::load::run(data));
