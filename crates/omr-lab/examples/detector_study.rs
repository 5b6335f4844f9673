//! The wheel monitor of `rbf` (omr-core's `WheelMonitor`, issue 17 part 2), measured: the
//! unreported wheel failure of the fault campaign (detection delay, which wheel, recovery),
//! and every no-fault case it must stay silent on (the fault campaign's other cases, the
//! built-in scenarios, the Monte Carlo campaign over +-30 % parameters).
//!
//! `cargo run --release -p omr-lab --example detector_study -- [monte-carlo runs] [seeds]`
//! (defaults 1000 and 3).

use omr_core::nalgebra::{SVector, Vector3};
use omr_core::{Verdict, WheelLayout, WheelMonitor};
use omr_lab::Perturbation;
use omr_lab::campaign::{FAULTS, fault_case, recovery};
use omr_sim::controllers::monitor::{MONITOR_DISTURBANCE, monitor_config};
use omr_sim::controllers::{self, Context};
use omr_sim::reference::ReferenceSample;
use omr_sim::runner::{RunOptions, run_with};
use omr_sim::scenario::{RobotSpec, Scenario};
use omr_sim::sensors::Measurement;
use omr_sim::{Command, Controller, RigidModel, Robot, Run, WheelGeometry};
use rayon::prelude::*;

/// Wraps `rbf` and notes when its monitor first excludes a wheel; with `OMR_DETECTOR_TRACE`
/// set, a copy of the monitor fed the same frames prints what it saw before that.
#[derive(Debug)]
struct Watch {
    inner: Box<dyn Controller>,
    first: Option<(f64, usize)>,
    mirror: Option<(WheelMonitor<f64, 4>, WheelLayout<f64, 4>, SVector<f64, 4>)>,
    trace: std::collections::VecDeque<(f64, Verdict<f64, 4>)>,
    label: String,
}

impl Controller for Watch {
    fn name(&self) -> &'static str {
        "rbf"
    }
    fn reset(&mut self) {
        self.inner.reset();
        self.first = None;
    }
    fn step(&mut self, meas: &Measurement, reference: &ReferenceSample, dt: f64) -> Command {
        let cmd = self.inner.step(meas, reference, dt);
        if let Some((m, l, t)) = &mut self.mirror {
            if meas.status == omr_sim::sensors::FrameStatus::Fresh {
                let w = SVector::<f64, 4>::from_fn(|i, _| meas.wheel_speeds[i]);
                let v = m.update(&meas.v, &w, t, dt);
                self.trace.push_back((meas.t, v));
                if self.trace.len() > trace_len() {
                    self.trace.pop_front();
                }
            } else {
                m.skip();
            }
            if dt > 0.0 {
                *t = l.allocate(&cmd.tau).torques + SVector::<f64, 4>::from_fn(|i, _| cmd.probe[i]);
            }
        }
        if self.first.is_none() {
            if let Some(k) = cmd.excluded.iter().position(|x| *x) {
                self.first = Some((meas.t, k));
                if self.mirror.is_some() {
                    println!("trace {} wheel {k} at {:.3}:", self.label, meas.t);
                    for (t, v) in self.trace.iter().step_by(trace_len() / 10) {
                        let f = |x: &[f64; 4]| x.iter().map(|y| format!("{y:6.2}")).collect::<Vec<_>>().join(" ");
                        println!(
                            "  {t:.3} delta [{:6.2} {:6.2} {:6.2}] deficit [{}] commanded [{}] suspect {:?} slip {} settling {} shared {} sat {}",
                            v.delta[0],
                            v.delta[1],
                            v.delta[2],
                            f(&v.deficit),
                            f(&v.commanded),
                            v.suspect,
                            v.slipping,
                            v.settling,
                            v.shared,
                            v.saturated
                        );
                    }
                }
            }
        }
        cmd
    }
    fn sent_with(&mut self, cmd: &Command, extra: &Vector3<f64>) -> Vector3<f64> {
        self.inner.sent_with(cmd, extra)
    }
    fn neurons(&self) -> usize {
        self.inner.neurons()
    }
}

/// Frames of the trace (`OMR_DETECTOR_TRACE=<frames>`, default 80).
fn trace_len() -> usize {
    std::env::var("OMR_DETECTOR_TRACE").ok().and_then(|s| s.parse().ok()).unwrap_or(80).max(10)
}

type Result<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;

/// `rbf` built for `sc`'s nominal robot, run on `plant` (a perturbed robot) if given.
fn watched(sc: &Scenario, plant: Option<&Robot>, seed: u64) -> Result<(Option<(f64, usize)>, Run)> {
    let nominal = sc.robot();
    let mut sc = sc.clone();
    sc.controller.monitor = Some(true);
    let sc = &sc;
    let inner = controllers::build("rbf", &Context::of(sc, &nominal))?;
    let mirror = if std::env::var_os("OMR_DETECTOR_TRACE").is_some() {
        let WheelGeometry::Mecanum { lx, ly } = nominal.wheels else { return Err("trace: mecanum only".into()) };
        let l = WheelLayout::mecanum(lx, ly, nominal.wheel.radius, nominal.motor.torque_max)?;
        let model = RigidModel::new(&nominal, sc.friction)?;
        let c = monitor_config(&nominal, &model, sc.friction, &l, MONITOR_DISTURBANCE);
        Some((WheelMonitor::new(c, &l)?, l, SVector::zeros()))
    } else {
        None
    };
    let label = format!("{} seed {seed}", sc.name);
    let mut w = Watch { inner, first: None, mirror, trace: Default::default(), label };
    let mut s = sc.clone();
    if let Some(r) = plant {
        s.robot = RobotSpec::Inline(Box::new(r.clone()));
        s.payload = None;
    }
    let run = run_with(&s, &mut w, &RunOptions { seed: Some(seed), ..RunOptions::default() })?;
    Ok((w.first, run))
}

fn main() -> Result<()> {
    let mc_runs: u64 = std::env::args().nth(1).map_or(Ok(1000), |s| s.parse())?;
    let seeds: u64 = std::env::args().nth(2).map_or(Ok(3), |s| s.parse())?;

    println!("## The unreported failure (wheel 1 at 20 s)");
    let case = fault_case("wheel-failure-unreported")?;
    for seed in 1..=seeds {
        let (first, run) = watched(&case.scenario, None, seed)?;
        let rec = recovery(&run.series, case.fault_at, 1.0, 10.0).ok_or("no recovery data")?;
        match first {
            Some((t, k)) => println!(
                "seed {seed}: wheel {k} excluded at {:.3} s ({:.0} ms after the fault); recovery {} (peak {:.2} mm, before {:.2} mm)",
                t,
                (t - case.fault_at) * 1000.0,
                rec.time.map_or("not within the run".into(), |x| format!("{x:.2} s")),
                rec.peak * 1e3,
                rec.before * 1e3
            ),
            None => println!("seed {seed}: not detected"),
        }
    }

    println!("## No failure: any exclusion is a false alarm");
    let mut cases: Vec<(String, Scenario, Option<Robot>, u64)> = Vec::new();
    for name in FAULTS.iter().filter(|n| !n.starts_with("wheel-failure")) {
        let c = fault_case(name)?;
        for seed in 1..=seeds {
            cases.push((format!("fault case {name}"), c.scenario.clone(), None, seed));
        }
    }
    for name in omr_sim::scenario::BUILTIN.iter().filter(|n| !n.contains("fault")) {
        let sc = Scenario::builtin(name)?;
        for seed in 1..=seeds {
            cases.push((format!("scenario {name}"), sc.clone(), None, seed));
        }
    }
    let mc = Scenario::builtin("paper-fig4")?;
    for i in 0..mc_runs {
        let p = Perturbation::sample(i, 0.3)?;
        cases.push((format!("monte-carlo {i}"), mc.clone(), Some(p.apply(&mc.robot())), p.seed));
    }
    let results: Vec<_> = cases
        .par_iter()
        .map(|(label, sc, plant, seed)| {
            (label.clone(), *seed, watched(sc, plant.as_ref(), *seed).map(|r| r.0).map_err(|e| e.to_string()))
        })
        .collect();
    let mut alarms = 0;
    for (label, seed, r) in &results {
        match r {
            Ok(Some((t, k))) => {
                alarms += 1;
                println!("FALSE ALARM {label} seed {seed}: wheel {k} at {t:.3} s");
            }
            Ok(None) => {}
            Err(e) => println!("{label} seed {seed}: error {e}"),
        }
    }
    println!("{} no-fault runs ({} Monte Carlo), {alarms} false alarms", results.len(), mc_runs);
    Ok(())
}
