//! Records the controller inputs of a closed-loop run for the dormancy benchmark
//! (`benches/benches/dormancy.rs`), into `benches/data/eq35_k400_inputs.bin`.
//!
//! The run: the independent plant of `omr_tests` on the paper's eq. 35 reference
//! (`Scenario::paper(5.0, 1)`: the walker, the random bounded disturbance, 1 kHz),
//! `Config::paper()` with K = 400, f64, all neurons awake. Recorded: four windows of
//! 1024 steps starting at t = 30, 50, 70 and 90 s, evenly spaced over the run after its
//! 20 s transient, so that the replay sees the whole range of the reference (the ends of
//! the segment, where few random centers are near, and its middle, where many are),
//! each step as the 15 input numbers `q, v, q_d, dq_d, ddq_d` and `dt`.
//!
//! Format (little-endian): the 8 bytes `OMRIN1\0\0`, a u32 step count, a u32 number of
//! values per step (16), then the values as f32, step after step.
//!
//! Run: `cargo run --release -p omr-tests --example record_bench_inputs [-- PATH]`

use std::io::Write;

use omr_core::nalgebra::Vector3;
use omr_core::{Config, Controller, Input};
use omr_tests::{Plant, Scenario};

const K: usize = 400;
const WINDOWS: [f64; 4] = [30.0, 50.0, 70.0, 90.0];
const WINDOW: usize = 1024;
const STEPS: usize = WINDOWS.len() * WINDOW;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../benches/data/eq35_k400_inputs.bin").to_string());
    let sc = Scenario::paper(5.0, 1);
    let mut ctrl = Box::new(Controller::<f64, K>::new(Config::paper()).expect("valid config"));
    let mut plant = Plant::new(sc.plant, sc.q0);
    let mut dist = sc.disturbance.clone();
    let starts = WINDOWS.map(|t| (t / sc.dt).round() as usize);
    let total = (sc.duration / sc.dt).round() as usize;
    assert!(starts.iter().all(|&s| s + WINDOW <= total));
    let mut values: Vec<f32> = Vec::with_capacity(STEPS * 16);
    for k in 0..total {
        let t = k as f64 * sc.dt;
        let (q_d, dq_d, ddq_d) = sc.reference.at(t);
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let input = Input { q: v3(plant.q), v: v3(plant.v), q_d: v3(q_d), dq_d: v3(dq_d), ddq_d: v3(ddq_d) };
        if starts.iter().any(|&s| (s..s + WINDOW).contains(&k)) {
            for a in [plant.q, plant.v, q_d, dq_d, ddq_d] {
                values.extend(a.iter().map(|&x| x as f32));
            }
            values.push(sc.dt as f32);
        }
        let out = ctrl.step(&input, sc.dt);
        plant.step([out.tau[0], out.tau[1], out.tau[2]], dist.at(t), sc.dt);
    }
    let mut bytes = Vec::with_capacity(16 + 4 * values.len());
    bytes.extend_from_slice(b"OMRIN1\0\0");
    bytes.extend_from_slice(&(STEPS as u32).to_le_bytes());
    bytes.extend_from_slice(&16u32.to_le_bytes());
    for v in &values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let mut f = std::fs::File::create(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    f.write_all(&bytes).expect("write");
    println!("wrote {STEPS} steps ({} bytes) to {path}", bytes.len());
}
