//! Monte Carlo of `paper-fig4` (docs/results.md, "Monte Carlo"): `--runs` runs, each with
//! its own disturbance realization and mass, inertia and floor friction scaled by factors
//! uniform in `1 +- spread` ([`omr_sim::Perturbation::sample`]), the controller built for
//! the nominal robot. Prints the distribution of the position error after the transient
//! and checks every run against the bound; exit code 1 if one exceeds it.
//!
//! `cargo run --release -p omr-sim --example monte_carlo -- --runs 1000`

use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use omr_sim::{Perturbation, RunOptions, Scenario, run_perturbed};
use rayon::prelude::*;

#[derive(Parser, Debug)]
#[command(about = "Monte Carlo of paper-fig4 over disturbance, mass, inertia and friction")]
struct Args {
    /// Number of runs.
    #[arg(long, default_value_t = 1000)]
    runs: u64,
    /// First sample index (runs are samples first..first + runs).
    #[arg(long, default_value_t = 0)]
    first: u64,
    /// Relative spread of mass, inertia and friction (0.3: +-30 %).
    #[arg(long, default_value_t = 0.3)]
    spread: f64,
    /// Controller (rbf, rbf-paper, pd, ct).
    #[arg(long, default_value = "rbf")]
    controller: String,
    /// Simulated time per run, s (at most the scenario's 100 s).
    #[arg(long, default_value_t = 100.0)]
    duration: f64,
    /// Bound on every run's max position error after the 10 s transient, m.
    #[arg(long, default_value_t = omr_sim::campaign::MONTE_CARLO_BOUND)]
    bound: f64,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn main() -> ExitCode {
    let a = Args::parse();
    match campaign(&a) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn campaign(a: &Args) -> Result<bool, Box<dyn std::error::Error>> {
    let mut sc = Scenario::builtin("paper-fig4")?;
    sc.transient = Some(omr_sim::campaign::MONTE_CARLO_TRANSIENT);
    let opts = RunOptions { duration: Some(a.duration), sample_rate: 0.0, ..RunOptions::default() };
    let samples: Vec<Perturbation> =
        (a.first..a.first + a.runs).map(|i| Perturbation::sample(i, a.spread)).collect::<Result<_, _>>()?;
    let bar = ProgressBar::new(a.runs);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}")?);
    let t0 = Instant::now();
    let results: Vec<(Perturbation, f64, f64, f64)> = samples
        .par_iter()
        .map(|p| {
            let r = run_perturbed(&sc, &a.controller, p, &opts)?;
            bar.inc(1);
            let m = r.metrics;
            Ok((*p, m.position_max_after, m.position_rms_after, m.ultimate_s))
        })
        .collect::<Result<_, omr_sim::ScenarioError>>()?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let stats = |f: &dyn Fn(&(Perturbation, f64, f64, f64)) -> f64| {
        let mut v: Vec<f64> = results.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (mean, percentile(&v, 0.5), percentile(&v, 0.9), percentile(&v, 0.99), v[v.len() - 1])
    };
    println!(
        "paper-fig4, controller `{}`, {} runs (samples {}..{}), spread +-{:.0} %, {} s each, transient {} s; {:.1} s wall",
        a.controller,
        a.runs,
        a.first,
        a.first + a.runs,
        a.spread * 100.0,
        a.duration,
        omr_sim::campaign::MONTE_CARLO_TRANSIENT,
        wall
    );
    println!("| quantity | mean | p50 | p90 | p99 | max |");
    println!("|---|---|---|---|---|---|");
    for (name, unit, f) in [
        (
            "max position error after the transient",
            1e3,
            &(|r: &(Perturbation, f64, f64, f64)| r.1) as &dyn Fn(&_) -> f64,
        ),
        ("RMS position error after the transient", 1e3, &|r: &(Perturbation, f64, f64, f64)| r.2),
        ("ultimate ||s|| (last 10 %)", 1e3, &|r: &(Perturbation, f64, f64, f64)| r.3),
    ] {
        let (mean, p50, p90, p99, max) = stats(f);
        let u = if name.contains("||s||") { "mm/s" } else { "mm" };
        println!(
            "| {name} | {:.3} {u} | {:.3} {u} | {:.3} {u} | {:.3} {u} | {:.3} {u} |",
            mean * unit,
            p50 * unit,
            p90 * unit,
            p99 * unit,
            max * unit
        );
    }
    let worst = results.iter().max_by(|x, y| x.1.total_cmp(&y.1)).ok_or("no runs")?;
    println!(
        "worst run: mass x{:.3}, inertia x{:.3}, friction x{:.3}, seed {}: {:.3} mm",
        worst.0.mass,
        worst.0.inertia,
        worst.0.friction,
        worst.0.seed,
        worst.1 * 1e3
    );
    let above = results.iter().filter(|r| r.1 > a.bound).count();
    println!("bound {:.1} mm: {above} of {} runs above it", a.bound * 1e3, a.runs);
    Ok(above == 0)
}
