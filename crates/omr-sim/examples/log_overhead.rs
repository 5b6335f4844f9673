//! What MCAP logging costs: wall time of the same run without a log, with the 100 Hz log
//! and with the full-rate log (alternated, median of the repeats), and the log's size per
//! simulated minute. The figures of BENCHMARKS.md "MCAP log".
//!
//! `cargo run --release -p omr-sim --example log_overhead -- [scenario] [controller] [seconds] [repeats] [100hz-only]`
//! (default `paper-fig4 rbf 30 5`; a fifth argument runs the 100 Hz log alone, for a profiler).

use std::time::Instant;

use omr_sim::logging::{LogOptions, McapLogger};
use omr_sim::{RunOptions, Scenario, run, run_observed};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("paper-fig4", String::as_str);
    let controller = args.get(1).map_or("rbf", String::as_str);
    let seconds: f64 = args.get(2).map_or(Ok(30.0), |s| s.parse())?;
    let repeats: usize = args.get(3).map_or(Ok(5), |s| s.parse())?;
    let sc = Scenario::builtin(name)?;
    if args.get(4).is_some() {
        let path = std::env::temp_dir().join(format!("omr-log-profile-{}.mcap", std::process::id()));
        for _ in 0..repeats {
            let mut log = McapLogger::create(&path, &LogOptions::default())?;
            run_observed(&sc, controller, &RunOptions { duration: Some(seconds), ..RunOptions::default() }, &mut log)?;
        }
        std::fs::remove_file(&path)?;
        return Ok(());
    }
    let opts = RunOptions { duration: Some(seconds), ..RunOptions::default() };
    let dir = std::env::temp_dir().join(format!("omr-log-overhead-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let modes: [(&str, Option<f64>); 3] = [("no log", None), ("log 100 Hz", Some(100.0)), ("log full rate", Some(0.0))];
    let mut walls = vec![Vec::new(); modes.len()];
    let mut sizes = vec![0u64; modes.len()];
    let reference = run(&sc, controller, &opts)?;
    for _ in 0..repeats {
        for (i, (_, rate)) in modes.iter().enumerate() {
            let t0 = Instant::now();
            let r = match rate {
                None => run(&sc, controller, &opts)?,
                Some(rate) => {
                    let path = dir.join("run.mcap");
                    let mut log = McapLogger::create(&path, &LogOptions { rate: *rate, ..LogOptions::default() })?;
                    let r = run_observed(&sc, controller, &opts, &mut log)?;
                    sizes[i] = std::fs::metadata(&path)?.len();
                    r
                }
            };
            walls[i].push(t0.elapsed().as_secs_f64());
            assert_eq!(r.metrics, reference.metrics, "a logged run must be the same run");
        }
    }
    println!("{name} with {controller}, {seconds} s simulated, median of {repeats} alternated runs\n");
    println!("| mode | wall | overhead | log size | per simulated minute |\n|---|---|---|---|---|");
    let base = median(&mut walls[0].clone());
    for (i, (label, rate)) in modes.iter().enumerate() {
        let w = median(&mut walls[i]);
        let (size, per_min) = match rate {
            None => ("-".to_string(), "-".to_string()),
            Some(_) => (
                format!("{:.2} MB", sizes[i] as f64 / 1e6),
                format!("{:.2} MB", sizes[i] as f64 / 1e6 * 60.0 / seconds),
            ),
        };
        println!("| {label} | {w:.3} s | {:+.1} % | {size} | {per_min} |", 100.0 * (w / base - 1.0));
    }
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}
