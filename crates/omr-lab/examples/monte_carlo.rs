//! Monte Carlo of `paper-fig4` (docs/results.md, "Monte Carlo"): `--runs` runs, each with
//! its own disturbance realization and mass, inertia and floor friction scaled by factors
//! uniform in `1 +- spread` ([`omr_lab::Perturbation::sample`]), the controller built for
//! the nominal robot. Prints the distribution of the position error after the transient
//! and checks every run against the bound; exit code 1 if one exceeds it.
//!
//! `cargo run --release -p omr-lab --example monte_carlo -- --runs 1000`

use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use omr_lab::{Perturbation, run_perturbed};
use omr_sim::{RunOptions, Scenario};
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
    #[arg(long, default_value_t = omr_lab::campaign::MONTE_CARLO_BOUND)]
    bound: f64,
}

/// A row of the table: name, unit, the quantity.
type Row = (&'static str, &'static str, fn(&Outcome) -> f64);

/// What one run measured.
struct Outcome {
    p: Perturbation,
    max_after: f64,
    rms_after: f64,
    ultimate: f64,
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
    sc.transient = Some(omr_lab::campaign::MONTE_CARLO_TRANSIENT);
    let opts = RunOptions { duration: Some(a.duration), sample_rate: 0.0, ..RunOptions::default() };
    let samples: Vec<Perturbation> =
        (a.first..a.first + a.runs).map(|i| Perturbation::sample(i, a.spread)).collect::<Result<_, _>>()?;
    let bar = ProgressBar::new(a.runs);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}")?);
    let t0 = Instant::now();
    let results: Vec<Outcome> = samples
        .par_iter()
        .map(|p| {
            let r = run_perturbed(&sc, &a.controller, p, &opts)?;
            bar.inc(1);
            let m = r.metrics;
            Ok(Outcome {
                p: *p,
                max_after: m.position_max_after,
                rms_after: m.position_rms_after,
                ultimate: m.ultimate_s,
            })
        })
        .collect::<Result<_, omr_sim::ScenarioError>>()?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "paper-fig4, controller `{}`, {} runs (samples {}..{}), spread +-{:.0} %, {} s each, transient {} s; {:.1} s wall",
        a.controller,
        a.runs,
        a.first,
        a.first + a.runs,
        a.spread * 100.0,
        a.duration,
        omr_lab::campaign::MONTE_CARLO_TRANSIENT,
        wall
    );
    println!("| quantity | mean | p50 | p90 | p99 | max |");
    println!("|---|---|---|---|---|---|");
    let rows: [Row; 3] = [
        ("max position error after the transient", "mm", |o| o.max_after),
        ("RMS position error after the transient", "mm", |o| o.rms_after),
        ("ultimate ||s|| (last 10 %)", "mm/s", |o| o.ultimate),
    ];
    for (name, u, f) in rows {
        let mut v: Vec<f64> = results.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let [p50, p90, p99] = [0.5, 0.9, 0.99].map(|q| percentile(&v, q));
        let max = v[v.len() - 1];
        println!(
            "| {name} | {:.3} {u} | {:.3} {u} | {:.3} {u} | {:.3} {u} | {:.3} {u} |",
            mean * 1e3,
            p50 * 1e3,
            p90 * 1e3,
            p99 * 1e3,
            max * 1e3
        );
    }
    let worst = results.iter().max_by(|x, y| x.max_after.total_cmp(&y.max_after)).ok_or("no runs")?;
    println!(
        "worst run: mass x{:.3}, inertia x{:.3}, friction x{:.3}, seed {}: {:.3} mm",
        worst.p.mass,
        worst.p.inertia,
        worst.p.friction,
        worst.p.seed,
        worst.max_after * 1e3
    );
    let above = results.iter().filter(|r| r.max_after > a.bound).count();
    println!("bound {:.1} mm: {above} of {} runs above it", a.bound * 1e3, a.runs);
    Ok(above == 0)
}
