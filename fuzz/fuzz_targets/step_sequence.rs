//! A config tweak and a sequence of steps, resets and save/load round trips: see
//! `omr_fuzz::step_sequence`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use omr_fuzz::step_sequence::{Case, run};

fuzz_target!(|case: Case| run(&case));
