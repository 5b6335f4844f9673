//! Every built-in scenario (or those named) with every controller: the metrics table.
//!
//! `cargo run --release -p omr-sim --example compare -- [scenario,...] [controller,...] [seed]`

use std::time::Instant;

use omr_sim::{BUILTIN, CONTROLLERS, RunOptions, Scenario, run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let list = |i: usize, all: &[&str]| -> Vec<String> {
        match args.get(i) {
            Some(a) if a != "all" => a.split(',').map(String::from).collect(),
            _ => all.iter().map(|s| s.to_string()).collect(),
        }
    };
    let seed = args.get(2).map(|s| s.parse::<u64>()).transpose()?;
    println!(
        "| scenario | controller | pos RMS | pos RMS after | pos max after | heading RMS after | wrench RMS | \
         saturated | slipping | final ||W|| | max ||W|| | awake | ultimate ||s|| | eq. 31 | wall |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for name in list(0, &BUILTIN) {
        let sc = Scenario::builtin(&name)?;
        for c in list(1, &CONTROLLERS) {
            let t0 = Instant::now();
            let r = run(&sc, &c, &RunOptions { seed, ..RunOptions::default() })?;
            let wall = t0.elapsed().as_secs_f64();
            let m = &r.metrics;
            let bound = m.theorem1.map_or("-".to_string(), |t| format!("{:.4}", t.bound));
            println!(
                "| {name} | {c} | {:.2} mm | {:.3} mm | {:.2} mm | {:.2} mrad | {:.1} | {:.3} | {:.3} | {:.2} | {:.2} | {} | {:.4} | {bound} | {:.2} s |",
                m.position_rms * 1e3,
                m.position_rms_after * 1e3,
                m.position_max_after * 1e3,
                m.heading_rms_after * 1e3,
                m.wrench_rms,
                m.saturation_fraction,
                m.slip_fraction,
                m.final_w_norm,
                m.w_max,
                m.awake,
                m.ultimate_s,
                wall
            );
        }
    }
    Ok(())
}
