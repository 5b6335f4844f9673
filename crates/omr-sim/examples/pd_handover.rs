//! The PD assist's hand-over: does the end of its fade (cosine from 1 to 0 over
//! `pd_fade`) bump the tracking error? For `rbf` on a scenario, the position error
//! (100 Hz samples of the true state, 60 s runs) just before the end of the fade
//! `[T-3, T-1)`, around it `[T-1, T+3)` and after it `[T+3, T+10)`, for several fade
//! lengths `T`, beside the same windows of a run without the assist (its gains zero): the
//! reference's own ups and downs are in both, a hand-over bump only in the first.
//!
//! `cargo run --release -p omr-sim --example pd_handover -- [scenario,...] [fade,...] [seed,...]`
//! (defaults `paper-fig4,figure-eight`, `5,10,20`, `1,2,3`).

use omr_sim::{RunOptions, Scenario, run};

/// RMS and max of the position error over samples with `t` in `[a, b)`.
fn window(t: &[f64], e: &[f64], a: f64, b: f64) -> (f64, f64) {
    let (mut s2, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for (&ti, &ei) in t.iter().zip(e) {
        if ti >= a && ti < b {
            s2 += ei * ei;
            max = max.max(ei);
            n += 1;
        }
    }
    ((s2 / n.max(1) as f64).sqrt(), max)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let scenarios = arg(0, "paper-fig4,figure-eight");
    let fades: Vec<f64> = arg(1, "5,10,20").split(',').map(str::parse).collect::<Result<_, _>>()?;
    let seeds: Vec<u64> = arg(2, "1,2,3").split(',').map(str::parse).collect::<Result<_, _>>()?;
    println!(
        "| scenario | seed | fade T | max [T-3, T-1) | max [T-1, T+3) | ratio | same window, no assist | \
         RMS [T-1, T+3) | no assist | RMS [T+3, T+10) | no assist |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let errors = |sc: &Scenario, seed: u64| -> Result<(Vec<f64>, Vec<f64>), Box<dyn std::error::Error>> {
        let opts = RunOptions { seed: Some(seed), duration: Some(60.0), ..RunOptions::default() };
        let r = run(sc, "rbf", &opts)?;
        let s = &r.series;
        let e = s.q.iter().zip(&s.q_d).map(|(q, d)| ((d[0] - q[0]).powi(2) + (d[1] - q[1]).powi(2)).sqrt()).collect();
        Ok((s.t.clone(), e))
    };
    for name in scenarios.split(',') {
        for &seed in &seeds {
            // The assist off (its gains zero): the reference for the same windows.
            let mut off = Scenario::builtin(name)?;
            off.controller.pd_kp = Some([0.0; 3]);
            off.controller.pd_kv = Some([0.0; 3]);
            let (t0, e0) = errors(&off, seed)?;
            for &fade in &fades {
                let mut sc = Scenario::builtin(name)?;
                sc.controller.pd_fade = Some(fade);
                let (t, e) = errors(&sc, seed)?;
                let (_, mb) = window(&t, &e, fade - 3.0, fade - 1.0);
                let (ra, ma) = window(&t, &e, fade - 1.0, fade + 3.0);
                let (rp, _) = window(&t, &e, fade + 3.0, fade + 10.0);
                let (ra0, ma0) = window(&t0, &e0, fade - 1.0, fade + 3.0);
                let (rp0, _) = window(&t0, &e0, fade + 3.0, fade + 10.0);
                println!(
                    "| {name} | {seed} | {fade} s | {:.3} mm | {:.3} mm | {:.2} | {:.3} mm | {:.3} mm | {:.3} mm | {:.3} mm | {:.3} mm |",
                    mb * 1e3,
                    ma * 1e3,
                    ma / mb,
                    ma0 * 1e3,
                    ra * 1e3,
                    ra0 * 1e3,
                    rp * 1e3,
                    rp0 * 1e3
                );
            }
        }
    }
    Ok(())
}
