//! The drift soak (docs/results.md, "Drift soak"): `rbf-paper` holding a fixed set-point
//! under a random bounded disturbance for an hour (3.6 million 1 ms steps), once with the
//! e-modification and once with `zeta = 0` and no weight bound; the least-squares trend of
//! `||W||_F` over the second half.
//!
//! `cargo run --release -p omr-lab --example drift_soak -- --duration 3600 --zeta 0.01,0`

use std::time::Instant;

use clap::Parser;
use indicatif::ProgressBar;
use omr_lab::campaign::drift_soak;

#[derive(Parser, Debug)]
#[command(about = "Drift soak: ||W|| trend of rbf-paper at a fixed set-point under a bounded disturbance")]
struct Args {
    /// Simulated time per run, s.
    #[arg(long, default_value_t = 3600.0)]
    duration: f64,
    /// The e-modification gains to run, comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = [0.01, 0.0])]
    zeta: Vec<f64>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = Args::parse();
    let bar = ProgressBar::new(a.zeta.len() as u64);
    let mut rows = Vec::new();
    for &zeta in &a.zeta {
        let t0 = Instant::now();
        let s = drift_soak(zeta, a.duration)?;
        rows.push((zeta, s, t0.elapsed().as_secs_f64()));
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!(
        "rbf-paper at a fixed set-point, random bounded disturbance +-(3 N, 3 N, 2 N m) every 50 ms, {} s",
        a.duration
    );
    println!(
        "| zeta | steps | ||W|| at T/2 | ||W|| at T | mean ||W|| (2nd half) | slope (2nd half) | rise over the half / mean | position RMS (2nd half) | wall |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (zeta, s, wall) in rows {
        println!(
            "| {zeta} | {} | {:.4} | {:.4} | {:.4} | {:.3e} /s | {:+.4} | {:.3} mm | {wall:.1} s |",
            s.steps,
            s.half,
            s.end,
            s.mean,
            s.slope,
            s.relative_rise(a.duration),
            s.position_rms * 1e3
        );
    }
    Ok(())
}
