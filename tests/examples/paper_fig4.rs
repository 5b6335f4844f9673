//! The paper's fig. 4 experiment on the independent plant of `omr_tests`: eq. 35
//! reference, the paper's gains (`Config::paper()`, 25 neurons), 100 s at 1 ms, the
//! random bounded disturbance (||tau_d|| <= d_B = 5 N, redrawn every 50 ms), a walker
//! of 80 kg and 10 kg m^2 with D = diag(20, 20, 4). Prints the tracking metrics and the
//! ultimate ||s|| against the bounds of eqs. 31 and 34; beside the paper's row, the same
//! run with the network frozen (gamma = 0), with the paper's discontinuous robust term
//! (delta = 0), and on a figure-eight with heading.
//!
//! Run: `cargo run --release -p omr-tests --example paper_fig4 [-- SEED]`

use omr_core::{Config, PaperController};
use omr_tests::{Reference, Scenario, run_closed_loop};

fn main() {
    let seed: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let rows: [(&str, Reference, Option<f64>, bool); 6] = [
        ("eq. 35, paper config", Reference::PaperLine, None, true),
        ("eq. 35, network frozen", Reference::PaperLine, None, false),
        ("eq. 35, delta = 0", Reference::PaperLine, Some(0.0), true),
        ("figure-eight, paper config", Reference::figure_eight(), None, true),
        ("figure-eight, network frozen", Reference::figure_eight(), None, false),
        ("figure-eight, delta = 0", Reference::figure_eight(), Some(0.0), true),
    ];
    let sc0 = Scenario::paper(Config::<f64>::paper().d_b, seed);
    println!(
        "plant: m = {} kg, Iz = {} kg m^2, D = {:?}; dt = {} s, {} s, disturbance <= {} N ({} s hold), seed {seed}",
        sc0.plant.m,
        sc0.plant.iz,
        sc0.plant.d,
        sc0.dt,
        sc0.duration,
        sc0.disturbance.norm_bound(),
        sc0.disturbance.hold
    );
    println!(
        "errors after the transient: t >= {} s; ultimate ||s||: max over the last {} s\n",
        sc0.transient, sc0.tail
    );
    println!(
        "| {:<29} | {:>9} | {:>9} | {:>9} | {:>9} | {:>10} | {:>10} | {:>8} | {:>8} | {:>9} | {:>9} | {:>9} |",
        "run",
        "pos RMS",
        "pos max",
        "RMS aft.",
        "max aft.",
        "head RMS",
        "head aft.",
        "||W||end",
        "W_max",
        "ult ||s||",
        "eq. 31",
        "eq. 34"
    );
    println!("|{}|", ["---"; 12].join("|"));
    for (name, reference, delta, adapt) in rows {
        let mut sc = Scenario::paper(Config::<f64>::paper().d_b, seed);
        sc.reference = reference;
        let mut cfg = Config::paper();
        cfg.seed = seed;
        if let Some(d) = delta {
            cfg.boundary_layer = d;
        }
        if !adapt {
            cfg.gamma *= 0.0;
        }
        let mut ctrl = PaperController::<f64>::new(cfg).expect("valid config");
        let r = run_closed_loop(&mut ctrl, &sc);
        let b = r.bounds(&ctrl, &sc.plant);
        let eq31 = if adapt { format!("{:.5}", b.eq31) } else { "-".into() };
        println!(
            "| {:<29} | {:>7.2}mm | {:>7.2}mm | {:>7.2}mm | {:>7.2}mm | {:>6.2}mrad | {:>6.2}mrad | {:>8.3} | {:>8.3} | {:>9.5} | {:>9} | {:>9.5} |",
            name,
            1e3 * r.pos_rms,
            1e3 * r.pos_max,
            1e3 * r.pos_rms_after,
            1e3 * r.pos_max_after,
            1e3 * r.heading_rms,
            1e3 * r.heading_rms_after,
            r.w_final,
            r.w_max,
            r.s_ultimate,
            eq31,
            b.eq34
        );
    }
    println!("\neq. 31 = zeta W_max^2 / 4 / (D_qmin + Kd_min) with W_max = max ||W||_F of the run;");
    println!("eq. 34 adds eps_N + d_B to the numerator. Eq. 31 assumes continuous time, the discontinuous");
    println!("robust term (delta = 0) and an approximation error below eps_N: see tests/tests/it/closed_loop.rs.");
}
