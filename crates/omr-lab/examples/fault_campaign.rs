//! The fault campaign (docs/results.md, "Fault campaign"): every case of
//! `omr_lab::campaign::FAULTS` on `paper-fig4`, the recovery of the position error after it.
//!
//! `cargo run --release -p omr-lab --example fault_campaign -- [controller] [seed,...]`
//! (default `rbf`, seed 1, the scenario's own).

use omr_lab::campaign::{FAULTS, fault_case, recovery};
use omr_sim::{RunOptions, run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let controller = args.first().map_or("rbf", String::as_str);
    let seeds: Vec<u64> = match args.get(1) {
        Some(s) => s.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![1],
    };
    println!("controller `{controller}`, seeds {seeds:?}; level = RMS position error over a trailing 1 s window");
    println!(
        "| fault | seed | pre-fault level | peak level | peak at | recovery | RMS from fault + 10 s | max ||W|| before | max ||W|| after | refused steps | saturated | slipping |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for name in FAULTS {
        let case = fault_case(name)?;
        for &seed in &seeds {
            let r = run(&case.scenario, controller, &RunOptions { seed: Some(seed), ..RunOptions::default() })?;
            let rec = recovery(&r.series, case.fault_at, 1.0, 10.0).ok_or("series too short")?;
            let s = &r.series;
            let w_before =
                s.t.iter().zip(&s.w_norm).filter(|(t, _)| **t <= case.fault_at).map(|x| *x.1).fold(0.0, f64::max);
            let w_after =
                s.t.iter().zip(&s.w_norm).filter(|(t, _)| **t > case.fault_at).map(|x| *x.1).fold(0.0, f64::max);
            let late: Vec<f64> = (s.t.iter().zip(&s.q).zip(&s.q_d))
                .filter(|((t, _), _)| **t >= case.fault_at + 10.0)
                .map(|((_, q), q_d)| (q_d[0] - q[0]).powi(2) + (q_d[1] - q[1]).powi(2))
                .collect();
            let late = (late.iter().sum::<f64>() / late.len() as f64).sqrt();
            let m = &r.metrics;
            println!(
                "| {name} | {seed} | {:.3} mm | {:.3} mm | +{:.2} s | {} | {:.3} mm | {:.2} | {:.2} | {} | {:.4} | {:.4} |",
                rec.before * 1e3,
                rec.peak * 1e3,
                rec.peak_at - case.fault_at,
                rec.time.map_or("not within the run".to_string(), |t| format!("{t:.2} s")),
                late * 1e3,
                w_before,
                w_after,
                m.rejected_steps,
                m.saturation_fraction,
                m.slip_fraction,
            );
        }
    }
    Ok(())
}
