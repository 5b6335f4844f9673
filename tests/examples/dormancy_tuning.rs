//! Dormant neurons in closed loop: the independent plant of `omr_tests`
//! (`Scenario::paper(5.0, SEED)`: the walker, 100 s at 1 kHz, the random bounded
//! disturbance), on the figure-eight (`Reference::figure_eight()`) or the paper's eq. 35,
//! f64, K = 400 (or `OMR_K` = 25 or 100). For each configuration: the position RMS error
//! after the 20 s transient (our own, from the plant), awake neurons (mean over t >= 20 s
//! and the maximum there), steps per second at which the number awake changed, neurons
//! placed per second (a center that moved), and the controller's cost per step, timed by
//! replaying the recorded inputs through a fresh controller of the same configuration
//! (the replay repeats the closed loop's steps exactly; best of three passes).
//!
//! Rows: every neuron awake (`Config::paper()`), `Dormancy::default()`, the defaults
//! before the tuning (threshold 0.01, novelty 0.2, width factor 1 in [0.05, 5], 8 wake
//! checks), and the first probe (threshold 0.2, novelty 0.4, the old defaults
//! otherwise); or, with `specs`, all awake and the configurations given as
//! `thr,novelty,sleep_after,width_factor,min_width,max_width,wake_checks[,s_floor]`
//! (optionally followed by four input scales for `dv_r, v_r, v, q`; four scales alone:
//! all awake with that input scale).
//!
//! Run: `cargo run --release -p omr-tests --features omr-core/std --example dormancy_tuning
//! -- [SEED [eight|line [specs SPEC...]]]` (`omr-core/std` for the AVX kernels, as the
//! benches use). Environment: `OMR_K` (25, 100, 400), `OMR_CFG_SEED` (use SEED for the
//! centers too, not only the disturbance), `OMR_WIDTH` (the initial width of every
//! neuron, `Config::width`, in every row), `OMR_NO_TIMING` (skip the replay),
//! `OMR_TRACE` (awake count every 2.5 s and every placement on stderr). The tuning of `Dormancy::default()`
//! ran this over seeds 1-4, both references and K = 25, 100 and 400 (BENCHMARKS.md,
//! "Dormant neurons").

use std::time::Instant;

use omr_core::nalgebra::{SVector, Vector3};
use omr_core::{Config, Controller, Dormancy, INPUTS, Input};
use omr_tests::{Plant, Reference, Scenario, run_closed_loop, wrap};

struct Probe {
    rms_after: f64,
    awake_mean: f64,
    awake_max: usize,
    events_per_s: f64,
    placements_per_s: f64,
    ns_per_step: f64,
}

fn closed_loop<const K: usize>(cfg: Config<f64>, seed: u64, reference: Reference) -> Probe {
    let mut sc = Scenario::paper(5.0, seed);
    sc.reference = reference;
    let mut ctrl = Box::new(Controller::<f64, K>::new(cfg).expect("valid config"));
    let mut plant = Plant::new(sc.plant, sc.q0);
    let mut dist = sc.disturbance.clone();
    let steps = (sc.duration / sc.dt).round() as usize;
    let mut inputs = Vec::with_capacity(steps);
    let (mut pos2, mut n_after, mut awake_sum, mut awake_max, mut events) = (0.0, 0usize, 0usize, 0usize, 0usize);
    let mut last_awake = K;
    let mut placements = 0usize;
    let mut before = *ctrl.centers();
    let mut rows_before = [0usize; K];
    for k in 0..steps {
        let t = k as f64 * sc.dt;
        let (q_d, dq_d, ddq_d) = sc.reference.at(t);
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let input = Input { q: v3(plant.q), v: v3(plant.v), q_d: v3(q_d), dq_d: v3(dq_d), ddq_d: v3(ddq_d) };
        inputs.push(input);
        for (r, &id) in ctrl.neuron_ids().iter().enumerate() {
            rows_before[id as usize] = r;
        }
        let out = ctrl.step(&input, sc.dt);
        // A placement: some neuron's center moved (rows only permute otherwise).
        if cfg.dormancy.is_some() {
            let c = ctrl.centers();
            for (r, &id) in ctrl.neuron_ids().iter().enumerate() {
                let r0 = rows_before[id as usize];
                if (0..INPUTS).any(|i| before[(r0, i)] != c[(r, i)]) {
                    placements += 1;
                    if std::env::var_os("OMR_TRACE").is_some() {
                        eprintln!(
                            "t {t:7.3} placed neuron {id}, width {:.3}, ||s|| {:.4}",
                            ctrl.widths()[r],
                            out.s.norm()
                        );
                    }
                }
            }
            before = *c;
        }
        if std::env::var_os("OMR_TRACE").is_some() && k % 2500 == 0 {
            eprintln!("t {t:5.1} awake {} q {:.2} {:.2}", out.awake, plant.q[0], plant.q[1]);
        }
        if out.awake != last_awake {
            events += 1;
            last_awake = out.awake;
        }
        if t >= sc.transient {
            let e = [q_d[0] - plant.q[0], q_d[1] - plant.q[1], wrap(q_d[2] - plant.q[2])];
            pos2 += e[0] * e[0] + e[1] * e[1];
            n_after += 1;
            awake_sum += out.awake;
            awake_max = awake_max.max(out.awake);
        }
        plant.step([out.tau[0], out.tau[1], out.tau[2]], dist.at(t), sc.dt);
    }
    // The controller's cost alone: the same steps again on a fresh controller.
    let mut best = f64::INFINITY;
    let passes = if std::env::var_os("OMR_NO_TIMING").is_some() { 0 } else { 3 };
    for _ in 0..passes {
        let mut c = Box::new(Controller::<f64, K>::new(cfg).expect("valid config"));
        let t0 = Instant::now();
        let mut acc = 0.0;
        for inp in &inputs {
            acc += std::hint::black_box(c.step(std::hint::black_box(inp), sc.dt)).tau[0];
        }
        let dt = t0.elapsed().as_secs_f64();
        std::hint::black_box(acc);
        best = best.min(dt / inputs.len() as f64 * 1e9);
    }
    Probe {
        rms_after: (pos2 / n_after.max(1) as f64).sqrt(),
        awake_mean: awake_sum as f64 / n_after.max(1) as f64,
        awake_max,
        events_per_s: events as f64 / sc.duration,
        placements_per_s: placements as f64 / sc.duration,
        ns_per_step: best,
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let reference = match args.next().as_deref() {
        Some("line") => Reference::PaperLine,
        _ => Reference::figure_eight(),
    };
    let mode = args.next().unwrap_or_default();
    let paper = Config::<f64>::paper();
    let scaled = |s: [f64; 4]| {
        let mut v = SVector::<f64, INPUTS>::zeros();
        for k in 0..3 {
            v[k] = s[0];
            v[3 + k] = s[1];
            v[6 + k] = s[2];
            v[9 + k] = s[3];
        }
        v
    };
    let old = Dormancy {
        activation_threshold: 0.01,
        sleep_after: 0.5,
        wake_checks: 8,
        novelty_threshold: 0.2,
        s_floor: 0.01,
        width_factor: 1.0,
        min_width: 0.05,
        max_width: 5.0,
    };
    let mut rows: Vec<(String, Config<f64>)> = vec![("all awake (Config::paper)".into(), paper)];
    if mode != "specs" {
        rows.push(("Dormancy::default()".into(), Config { dormancy: Some(Dormancy::default()), ..paper }));
        rows.push(("the defaults before the tuning".into(), Config { dormancy: Some(old), ..paper }));
        let probe = Dormancy { activation_threshold: 0.2, novelty_threshold: 0.4, ..old };
        rows.push(("thr 0.2, novelty 0.4 (the issue's probe)".into(), Config { dormancy: Some(probe), ..paper }));
    } else {
        for spec in args.by_ref() {
            let f: Vec<f64> = spec.split(',').filter_map(|x| x.parse().ok()).collect();
            let mut cfg = paper;
            if f.len() >= 7 {
                cfg.dormancy = Some(Dormancy {
                    activation_threshold: f[0],
                    novelty_threshold: f[1],
                    sleep_after: f[2],
                    width_factor: f[3],
                    min_width: f[4],
                    max_width: f[5],
                    wake_checks: f[6] as usize,
                    s_floor: if f.len() == 8 || f.len() == 12 { f[7] } else { Dormancy::default().s_floor },
                });
            }
            if f.len() >= 11 || f.len() == 4 {
                let s4 = &f[f.len() - 4..];
                cfg.input_scale = scaled([s4[0], s4[1], s4[2], s4[3]]);
            }
            rows.push((spec, cfg));
        }
    }
    // A check of our loop against the library's runner on the reference row.
    let mut sc = Scenario::paper(5.0, seed);
    sc.reference = reference;
    let k: usize = std::env::var("OMR_K").ok().and_then(|k| k.parse().ok()).unwrap_or(400);
    let lib = match k {
        25 => run_closed_loop(&mut Box::new(Controller::<f64, 25>::new(paper).unwrap()), &sc),
        100 => run_closed_loop(&mut Box::new(Controller::<f64, 100>::new(paper).unwrap()), &sc),
        _ => run_closed_loop(&mut Box::new(Controller::<f64, 400>::new(paper).unwrap()), &sc),
    }
    .pos_rms_after;
    println!(
        "K = {k}, f64, {reference:?}, seed {seed}; run_closed_loop says {:.3} mm RMS after 20 s all awake\n",
        lib * 1e3
    );
    println!(
        "| config | RMS after | awake mean (max) | awake % | awake changes/s | placements/s | ns/step | speed-up |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut base_ns = None;
    for (name, mut cfg) in rows {
        if std::env::var_os("OMR_CFG_SEED").is_some() {
            cfg.seed = seed;
        }
        if let Some(w) = std::env::var("OMR_WIDTH").ok().and_then(|w| w.parse().ok()) {
            cfg.width = w;
        }
        let p = match k {
            25 => closed_loop::<25>(cfg, seed, reference),
            100 => closed_loop::<100>(cfg, seed, reference),
            _ => closed_loop::<400>(cfg, seed, reference),
        };
        let base = *base_ns.get_or_insert(p.ns_per_step);
        println!(
            "| {name} | {:.3} mm | {:.1} ({}) | {:.1} % | {:.1} | {:.1} | {:.0} | {:.2}x |",
            p.rms_after * 1e3,
            p.awake_mean,
            p.awake_max,
            100.0 * p.awake_mean / k as f64,
            p.events_per_s,
            p.placements_per_s,
            p.ns_per_step,
            base / p.ns_per_step
        );
    }
}
