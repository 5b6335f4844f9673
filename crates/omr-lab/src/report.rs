//! `omr-sim report`: `docs/results.md` and its figures under `docs/img/`, from one command.
//!
//! What it runs (every run seeded, so the page's tracking numbers are the same on every
//! rerun; only the timings -- step cost, wall time -- depend on the machine and its load):
//!
//! - **the paper, reproduced**: `paper-fig4` and `paper-fig5` with `rbf-paper` (the paper's
//!   gains and plain law), the scenario's own seed; path and error figures; RMS, max and
//!   transient length ([`settle_time`]);
//! - **comparison**: every controller x [`COMPARED`] x `seeds` seeds through
//!   [`crate::compare`] (the grid `omr-sim compare` runs);
//! - **ablation**: `rbf` ([`Config::improved`] with the prior) with each improvement off in
//!   turn ([`VARIANTS`]) on [`ABLATED`] x `ablation_seeds` seeds, and the step cost of each,
//!   timed interleaved in one process (min of batches, see [`time_interleaved`]);
//! - **the theorems, measured**: ultimate `||s||` of the comparison's RBF runs against
//!   eqs. (31) and (34) evaluated with each run's own `||W||` and disturbance;
//! - **scaling**: simulated seconds per wall second of the comparison's runs, and the
//!   benchmark figures quoted from BENCHMARKS.md (a hand-kept section file).
//!
//! Sections measured by long commands (fault campaign, Monte Carlo, drift soak, fuzzing) and the
//! quoted benchmark figures are read from `sections` ([`SECTIONS`]) and included verbatim:
//! the page never loses their numbers, and the long commands stay out of this one.
//!
//! Every number of the page's tables comes from a per-step trace of the true state
//! ([`RunData`]), the same instants the runner's [`Metrics`] use.

use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use omr_core::Config;
use omr_core::nalgebra::Vector3;

use crate::compare::{self, Cell, mean_sd};
use crate::plots::{PlotOptions, write_plot};
use omr_sim::CONTROLLERS;
use omr_sim::controllers::rbf::Rbf;
use omr_sim::controllers::{self, Command, Context, Controller};
use omr_sim::reference::ReferenceSample;
use omr_sim::runner::{Metrics, Run, RunError, RunOptions, Simulation};
use omr_sim::scenario::{Override, Scenario, ScenarioError};
use omr_sim::sensors::Measurement;

/// The scenarios of the comparison and of the theorems' table.
/// Every built-in scenario.
pub const COMPARED: [&str; 8] = [
    "paper-fig4",
    "paper-fig5",
    "figure-eight",
    "rounded-square",
    "circle",
    "payload-drop",
    "ice-patch",
    "wheel-fault",
];

/// The paper's figures 4 and 5.
pub const PAPER: [&str; 2] = ["paper-fig4", "paper-fig5"];

/// The name suffix of a paper scenario run on the `paper` robot preset (the paper's own
/// plant: viscous friction only) instead of the walker.
pub const PAPER_PLANT: &str = "-paper-plant";

/// The paper's scenarios on both plants: each as built in (the walker), then on the `paper`
/// preset (`robot=paper`, named `<name>-paper-plant`), through the same overrides as
/// `omr-sim run --set`.
pub fn paper_scenarios() -> Result<Vec<Scenario>, ScenarioError> {
    let mut out = Vec::new();
    for name in PAPER {
        let text =
            omr_sim::scenario::builtin_source(name).ok_or_else(|| ScenarioError::UnknownScenario(name.into()))?;
        out.push(Scenario::from_toml(text)?);
        let set = |s: &str| {
            Override::parse(s).map_err(|e| ScenarioError::Override { key: s.to_string(), message: e.to_string() })
        };
        out.push(Scenario::from_toml_with(text, &[set("robot=paper")?, set(&format!("name={name}{PAPER_PLANT}"))?])?);
    }
    Ok(out)
}

/// The controllers of the paper's section: its plain law, and the improved one (which has the
/// paper's offline pre-training, "final train error 0.01", as its prior).
pub const PAPER_CONTROLLERS: [&str; 2] = ["rbf-paper", "rbf"];

/// The scenarios of the ablation.
pub const ABLATED: [&str; 3] = ["paper-fig4", "figure-eight", "ice-patch"];

/// Section files included verbatim, in this order, after the generated sections.
pub const SECTIONS: [&str; 5] = ["scaling.md", "fault-campaign.md", "monte-carlo.md", "drift-soak.md", "fuzzing.md"];

/// The "first seconds" window of the ablation, s.
pub const FIRST_WINDOW: f64 = 10.0;

/// The fraction of the initial position error of [`RunData::to_fraction`].
pub const INITIAL_FRACTION: f64 = 0.1;

/// One ablation variant: its name, the edit of `rbf`'s config, whether the prior is
/// pre-trained, whether the nominal Coulomb rolling resistance is added to the wrench
/// (`controller.coulomb_model`).
pub type Variant = (&'static str, fn(&mut Config<f64>), bool, bool);

/// One recorded controller input: measurement, reference, `dt`.
pub type Input = (Measurement, ReferenceSample, f64);

/// The ablation's variants.
pub const VARIANTS: [Variant; 8] = [
    ("all on (`rbf`)", |_| {}, true, true),
    ("no Coulomb model term", |_| {}, true, false),
    ("boundary layer 0.05 m/s", |c| c.boundary_layer = 0.05, true, true),
    ("neither (`rbf` before 2026-12-25)", |c| c.boundary_layer = 0.05, true, false),
    ("no pre-trained NN-A", |_| {}, false, true),
    ("no dormancy", |c| c.dormancy = None, true, true),
    ("no PD assist", |c| c.pd = None, true, true),
    ("no leak toward A", |c| c.leak_to_prior = false, true, true),
];

/// What to generate and where.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportOptions {
    /// Output directory: `results.md` here, figures in `img/`, run data in `results-data/`
    /// (default `docs`).
    pub out: PathBuf,
    /// Directory of the included [`SECTIONS`] (default `docs/results`).
    pub sections: PathBuf,
    /// Seeds per scenario x controller of the comparison (default 20; 1 to 1000).
    pub seeds: u64,
    /// Seeds per scenario x variant of the ablation (default 5; 1 to 1000).
    pub ablation_seeds: u64,
    /// Run only this long, s (default: each scenario's duration).
    pub duration: Option<f64>,
    /// Rounds of the interleaved step-cost timer (default 2000; at least 1).
    pub timing_rounds: usize,
    /// Show a progress bar (default false).
    pub progress: bool,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            out: PathBuf::from("docs"),
            sections: PathBuf::from("docs/results"),
            seeds: 20,
            ablation_seeds: 5,
            duration: None,
            timing_rounds: 2000,
            progress: false,
        }
    }
}

/// Why the report could not be generated.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// An option is out of range.
    #[error("invalid `{field}`: {reason}")]
    Option {
        /// The option.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// An included section could not be read.
    #[error("cannot read section `{}`: {reason}", path.display())]
    Section {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A run failed or an output could not be written.
    #[error(transparent)]
    Run(#[from] RunError),
}

impl From<ScenarioError> for ReportError {
    fn from(e: ScenarioError) -> Self {
        Self::Run(RunError::Scenario(e))
    }
}

/// What the page keeps of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunData {
    /// Scenario name.
    pub scenario: String,
    /// Controller (or ablation variant) name.
    pub controller: String,
    /// Seed.
    pub seed: u64,
    /// The runner's metrics.
    pub metrics: Metrics,
    /// RMS position error over the physics steps with `0 < t < FIRST_WINDOW`, m.
    pub first_rms: f64,
    /// Position error at `t = 0`, m.
    pub initial_error: f64,
    /// The steady envelope: the largest position error over the second half of the run
    /// (`t > duration / 2`), m.
    pub envelope: f64,
    /// The transient length: [`settle_time`] with the band `envelope`, s.
    pub settle: Option<f64>,
    /// First time the position error is at or below [`INITIAL_FRACTION`] x `initial_error`, s.
    pub to_fraction: Option<f64>,
    /// Largest `||tau_d||` of the disturbance applied to the plant (N and N m mixed).
    pub d_max: f64,
    /// Eq. (34)'s bound with this run's `||W||` max and `d_max` (RBF controllers only).
    pub eq34: Option<f64>,
    /// Simulated time, s.
    pub duration: f64,
    /// Wall time of the run, s (the only number here that depends on the machine).
    pub wall: f64,
}

/// The last time `e[i]` (sampled every `dt` from `t = dt`) is above `band`: from then on it
/// stays at or below it (to within one sample). 0 if it never exceeds it, `None` if the last
/// sample does. The transient length of the paper's figures: how long until the error has
/// come down into its band for good.
pub fn settle_time(e: &[f64], dt: f64, band: f64) -> Option<f64> {
    match e.iter().rposition(|&x| x > band) {
        None => Some(0.0),
        Some(i) if i + 1 == e.len() => None,
        Some(i) => Some((i + 1) as f64 * dt),
    }
}

/// Per-step trace of a run: the position error and the largest disturbance.
struct Trace {
    e: Vec<f64>,
    e0: f64,
    d_max: f64,
}

impl Trace {
    fn new() -> Self {
        Self { e: Vec::new(), e0: 0.0, d_max: 0.0 }
    }
    fn error(sim: &Simulation<'_>) -> f64 {
        let r = sim.record();
        (r.reference.q[0] - r.state.q[0]).hypot(r.reference.q[1] - r.state.q[1])
    }
    fn start(&mut self, sim: &Simulation<'_>) {
        self.e.reserve_exact(sim.total_steps() as usize);
        self.e0 = Self::error(sim);
    }
    fn step(&mut self, sim: &Simulation<'_>) {
        self.e.push(Self::error(sim));
        self.d_max = self.d_max.max(sim.record().state.disturbance.norm());
    }
}

/// Runs `scenario` with `ctrl` and reduces it to [`RunData`] (plus the run, for its series).
fn trace_run(
    scenario: &Scenario,
    name: &str,
    ctrl: &mut dyn Controller,
    opts: &RunOptions,
) -> Result<(RunData, Run), ReportError> {
    let t0 = Instant::now();
    let mut sim = Simulation::new(scenario, ctrl, opts)?;
    let mut tr = Trace::new();
    tr.start(&sim);
    while !sim.done() {
        sim.step()?;
        tr.step(&sim);
    }
    let dt = sim.dt();
    let run = sim.finish()?;
    let wall = t0.elapsed().as_secs_f64();
    let first: Vec<f64> =
        tr.e.iter().enumerate().filter(|(i, _)| ((i + 1) as f64 * dt) < FIRST_WINDOW).map(|(_, x)| *x).collect();
    let first_rms = (first.iter().map(|x| x * x).sum::<f64>() / first.len().max(1) as f64).sqrt();
    let half = tr.e.len() / 2;
    let envelope = tr.e[half..].iter().copied().fold(0.0, f64::max);
    let to_fraction = tr.e.iter().position(|&x| x <= INITIAL_FRACTION * tr.e0).map(|i| (i + 1) as f64 * dt);
    let eps_n = controllers::configure(Config::paper(), &scenario.controller).map_err(ScenarioError::from)?.eps_n;
    let eq34 =
        run.metrics.theorem1.map(|t| (t.zeta * t.w_max * t.w_max / 4.0 + eps_n + tr.d_max) / (t.d_qmin + t.kd_min));
    let data = RunData {
        scenario: scenario.name.clone(),
        controller: name.to_string(),
        seed: run.seed,
        metrics: run.metrics.clone(),
        first_rms,
        initial_error: tr.e0,
        envelope,
        settle: settle_time(&tr.e, dt, envelope),
        to_fraction,
        d_max: tr.d_max,
        eq34,
        duration: run.duration,
        wall,
    };
    Ok((data, run))
}

/// Records every `every`-th call's input (up to `cap`) while stepping the controller inside.
#[derive(Debug)]
struct Recorder<'c> {
    inner: &'c mut Rbf,
    every: u64,
    cap: usize,
    n: u64,
    inputs: Vec<Input>,
}

impl Controller for Recorder<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn reset(&mut self) {
        self.inner.reset();
        self.n = 0;
        self.inputs.clear();
    }
    fn step(&mut self, meas: &Measurement, reference: &ReferenceSample, dt: f64) -> Command {
        if self.n % self.every == 0 && self.inputs.len() < self.cap {
            self.inputs.push((*meas, *reference, dt));
        }
        self.n += 1;
        self.inner.step(meas, reference, dt)
    }
    fn sent_with(&mut self, cmd: &Command, extra: &Vector3<f64>) -> Vector3<f64> {
        self.inner.sent_with(cmd, extra)
    }
    fn neurons(&self) -> usize {
        self.inner.neurons()
    }
}

/// Calls per timed batch and untimed calls before each.
const BATCH: usize = 256;
const WARM: usize = 32;

/// Step cost of each controller on its own recorded inputs, ns per call: (minimum, median)
/// over `rounds` batches, the controllers interleaved batch by batch so that all see the
/// same moments of load (the method of `benches/examples/step_min.rs`). The controllers go
/// on stepping (their state evolves as in a run).
pub fn time_interleaved(probes: &mut [(Rbf, Vec<Input>)], rounds: usize) -> Vec<(f64, f64)> {
    let mut samples = vec![Vec::with_capacity(rounds); probes.len()];
    let mut at = vec![0usize; probes.len()];
    let run = |c: &mut Rbf, inputs: &[Input], i: &mut usize, n: usize| {
        for _ in 0..n {
            let (m, r, dt) = &inputs[*i];
            black_box(c.step(black_box(m), black_box(r), black_box(*dt)).tau);
            *i = (*i + 1) % inputs.len();
        }
    };
    for _ in 0..rounds {
        for (k, (c, inputs)) in probes.iter_mut().enumerate() {
            if inputs.is_empty() {
                continue;
            }
            run(c, inputs, &mut at[k], WARM);
            let t0 = Instant::now();
            run(c, inputs, &mut at[k], BATCH);
            samples[k].push(t0.elapsed().as_nanos() as f64 / BATCH as f64);
        }
    }
    samples
        .into_iter()
        .map(|mut s| {
            if s.is_empty() {
                return (f64::NAN, f64::NAN);
            }
            s.sort_by(f64::total_cmp);
            (s[0], s[s.len() / 2])
        })
        .collect()
}

/// The machine: CPU model and cores (Linux `/proc`; "unknown" elsewhere).
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".to_string());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores")
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|| "unknown".to_string())
}

fn check(opts: &ReportOptions) -> Result<(), ReportError> {
    for (field, v) in [("seeds", opts.seeds), ("ablation_seeds", opts.ablation_seeds)] {
        if !(1..=1000).contains(&v) {
            return Err(ReportError::Option { field, reason: format!("{v} is outside 1 to 1000") });
        }
    }
    if let Some(d) = opts.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(ReportError::Option {
                field: "duration",
                reason: format!("{d} s: the run duration must be positive"),
            });
        }
    }
    if opts.timing_rounds == 0 {
        return Err(ReportError::Option { field: "timing_rounds", reason: "must be at least 1".to_string() });
    }
    Ok(())
}

fn bar(len: u64, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    let style = ProgressStyle::with_template("report [{bar:40}] {pos}/{len} runs {elapsed_precise} eta {eta}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    b.set_style(style);
    b
}

fn write(path: &Path, text: &str) -> Result<(), ReportError> {
    omr_sim::output::write(path, "--out", text.as_bytes()).map(drop).map_err(|e| RunError::from(e).into())
}

/// Generates the page; returns the paths written (the page first).
pub fn generate(opts: &ReportOptions) -> Result<Vec<PathBuf>, ReportError> {
    check(opts)?;
    // Included sections first: a missing one fails before minutes of runs.
    let mut included = Vec::new();
    for name in SECTIONS {
        let path = opts.sections.join(name);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| ReportError::Section { path: path.clone(), reason: e.to_string() })?;
        included.push(text);
    }
    let img = opts.out.join("img");
    let data_dir = opts.out.join("results-data");
    for d in [&opts.out, &img, &data_dir] {
        std::fs::create_dir_all(d).map_err(|e| RunError::output(d, e))?;
    }
    let load_start = load();
    let t_start = Instant::now();
    let compared: Vec<Scenario> = COMPARED.iter().map(|n| Scenario::builtin(n)).collect::<Result<_, _>>()?;
    let ablated: Vec<Scenario> = ABLATED.iter().map(|n| Scenario::builtin(n)).collect::<Result<_, _>>()?;
    let grid = compare::grid(&compared, &CONTROLLERS, opts.seeds);
    let ablation: Vec<(usize, &Scenario, u64)> = (0..VARIANTS.len())
        .flat_map(|v| {
            ablated.iter().flat_map(move |sc| (0..opts.ablation_seeds).map(move |i| (v, sc, sc.seed.wrapping_add(i))))
        })
        .collect();
    let papers = paper_scenarios()?;
    let pb = bar((grid.len() + ablation.len() + papers.len() * PAPER_CONTROLLERS.len()) as u64, opts.progress);
    let quiet = RunOptions { seed: None, duration: opts.duration, sample_rate: 0.0 };

    // The paper, reproduced on both plants: each scenario's own seed, the series for the figures.
    let mut paper = Vec::new();
    let mut written = vec![opts.out.join("results.md")];
    for sc in &papers {
        let name = &sc.name;
        for ctrl in PAPER_CONTROLLERS {
            let mut c = omr_sim::runner::build_controller(sc, ctrl)?;
            let (d, run) = trace_run(sc, ctrl, c.as_mut(), &RunOptions { sample_rate: 100.0, ..quiet.clone() })?;
            for plot in ["path.png", "errors.png"] {
                let file = img.join(format!("{name}-{ctrl}-{plot}"));
                write_plot(&run, plot, &file, &PlotOptions::default())?;
                written.push(file);
            }
            paper.push(d);
            pb.inc(1);
        }
    }

    // Comparison (the grid of `omr-sim compare`).
    let runs: Vec<RunData> = compare::run_grid(&grid, |cell: &Cell<'_>| {
        let mut c = omr_sim::runner::build_controller(cell.scenario, cell.controller)?;
        let o = RunOptions { seed: Some(cell.seed), ..quiet.clone() };
        let r = trace_run(cell.scenario, cell.controller, c.as_mut(), &o).map(|(d, _)| d);
        pb.inc(1);
        r
    })?;

    // Ablation.
    let abl: Vec<RunData> = {
        use rayon::prelude::*;
        let res: Vec<Result<RunData, ReportError>> = ablation
            .par_iter()
            .map(|&(v, sc, seed)| {
                let mut c = variant(sc, v)?;
                let o = RunOptions { seed: Some(seed), ..quiet.clone() };
                let r = trace_run(sc, VARIANTS[v].0, &mut c, &o).map(|(d, _)| d);
                pb.inc(1);
                r
            })
            .collect();
        res.into_iter().collect::<Result<_, _>>()?
    };
    pb.finish_and_clear();
    let runs_wall = t_start.elapsed().as_secs_f64();

    // Step cost of each variant, on inputs recorded from its own paper-fig4 run.
    let mut probes = Vec::new();
    for v in 0..VARIANTS.len() {
        let sc = &ablated[0];
        let mut c = variant(sc, v)?;
        let calls = opts.duration.map_or(sc.duration, |d| d.min(sc.duration)) / sc.dt / sc.control_ratio() as f64;
        let mut rec =
            Recorder { inner: &mut c, every: ((calls / 256.0) as u64).max(1), cap: 256, n: 0, inputs: Vec::new() };
        trace_run(sc, VARIANTS[v].0, &mut rec, &quiet)?;
        let inputs = std::mem::take(&mut rec.inputs);
        probes.push((c, inputs));
    }
    let load_timing = load();
    let costs = time_interleaved(&mut probes, opts.timing_rounds);

    // The run data, one row per run.
    let mut csv = String::from(
        "section,scenario,controller,seed,position_rms,position_rms_after,position_max_after,first_rms,settle,wrench_rms,wheel_energy,saturation_fraction,w_max,ultimate_s,eq31,eq34,d_max,duration,wall\n",
    );
    for (section, set) in [("paper", &paper), ("compare", &runs), ("ablation", &abl)] {
        for d in set.iter() {
            let m = &d.metrics;
            let _ = writeln!(
                csv,
                "{section},{},{},{},{:e},{:e},{:e},{:e},{},{:e},{:e},{:e},{:e},{:e},{},{},{:e},{},{:.4}",
                d.scenario,
                d.controller.replace(',', ";"),
                d.seed,
                m.position_rms,
                m.position_rms_after,
                m.position_max_after,
                d.first_rms,
                d.settle.map_or("".to_string(), |s| format!("{s}")),
                m.wrench_rms,
                m.wheel_energy,
                m.saturation_fraction,
                m.w_max,
                m.ultimate_s,
                m.theorem1.map_or("".to_string(), |t| format!("{:e}", t.bound)),
                d.eq34.map_or("".to_string(), |b| format!("{b:e}")),
                d.d_max,
                d.duration,
                d.wall,
            );
        }
    }
    let csv_path = data_dir.join("runs.csv");
    write(&csv_path, &csv)?;
    written.push(csv_path);

    // The page: the template filled with the values.
    let values = page_values(opts, &paper, &runs, &abl, &costs, &load_start, &load_timing, runs_wall, &included);
    let page = fill(TEMPLATE, &values);
    write(&written[0], &page)?;
    Ok(written)
}

/// The ablation variant `v` for `sc`.
fn variant(sc: &Scenario, v: usize) -> Result<Rbf, ScenarioError> {
    let (_, edit, pretrained, coulomb) = VARIANTS[v];
    let mut sc = sc.clone();
    sc.controller.coulomb_model = Some(coulomb);
    let robot = sc.robot();
    Ok(Rbf::variant(&Context::of(&sc, &robot), edit, pretrained)?)
}

fn mm(x: f64) -> String {
    format!("{:.3}", x * 1e3)
}

fn pm(v: &[f64], k: f64, digits: usize) -> String {
    let (m, s) = mean_sd(v);
    format!("{:.*} ± {:.*}", digits, m * k, digits, s * k)
}

fn max(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(f64::NEG_INFINITY, f64::max)
}

/// The page's prose: Markdown with named placeholders (`{seeds}`, `{paper_rows}`, ...),
/// valued by [`page_values`] and filled in by [`fill`]; the numbers and table rows are
/// formatted here, the words are there.
const TEMPLATE: &str = include_str!("../templates/report.md");

/// `template` with every `{name}` of `values` replaced by its value, in one pass (a value
/// is not searched for placeholders). A `{name}` not in `values` is left as written.
fn fill(template: &str, values: &[(&str, String)]) -> String {
    let mut out = String::with_capacity(template.len() * 2);
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        let name_len = after.find(|c: char| !(c.is_ascii_lowercase() || c == '_')).unwrap_or(after.len());
        let value = (after[name_len..].starts_with('}'))
            .then(|| values.iter().find(|(k, _)| *k == &after[..name_len]))
            .flatten();
        match value {
            Some((_, v)) => {
                out.push_str(v);
                rest = &after[name_len + 1..];
            }
            None => {
                out.push('{');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// The value of every placeholder of [`TEMPLATE`]: the numbers, the table rows (one line
/// each, joined by newlines) and the included sections.
#[allow(clippy::too_many_arguments)]
fn page_values(
    opts: &ReportOptions,
    paper: &[RunData],
    runs: &[RunData],
    abl: &[RunData],
    costs: &[(f64, f64)],
    load_start: &str,
    load_timing: &str,
    runs_wall: f64,
    included: &[String],
) -> Vec<(&'static str, String)> {
    let secs = |x: Option<f64>| x.map_or("not within the run".to_string(), |s| format!("{s:.3} s"));
    let paper_rows: Vec<String> = paper
        .iter()
        .map(|d| {
            let m = &d.metrics;
            format!(
                "| {} | {} | {} | {} | {} | {} | {:.3} | {} ({} mm) | {} | {:.5} |",
                d.scenario,
                d.controller,
                mm(m.position_rms),
                mm(m.position_max),
                mm(m.position_rms_after),
                mm(m.position_max_after),
                m.heading_rms_after * 1e3,
                secs(d.settle),
                mm(d.envelope),
                secs(d.to_fraction),
                m.ultimate_s,
            )
        })
        .collect();
    let paper_figures: Vec<String> = paper
        .iter()
        .map(|d| {
            format!(
                "![{0} / {1}: path, desired and actual](img/{0}-{1}-path.png)\n![{0} / {1}: errors over time](img/{0}-{1}-errors.png)",
                d.scenario, d.controller
            )
        })
        .collect();

    // The paper's law and the improved one on each plant, for the paragraph on what the plant
    // changes: RMS position error after the transient, mm.
    let after = |scenario: &str, controller: &str| {
        paper
            .iter()
            .find(|d| d.scenario == scenario && d.controller == controller)
            .map_or("(not run)".to_string(), |d| mm(d.metrics.position_rms_after))
    };
    let mut plant_values = Vec::new();
    for (fig, name) in [("four", PAPER[0]), ("five", PAPER[1])] {
        for (plant, scenario) in [("walker", name.to_string()), ("plant", format!("{name}{PAPER_PLANT}"))] {
            for (tag, c) in [("paper", "rbf-paper"), ("rbf", "rbf")] {
                plant_values.push((format!("{fig}_{plant}_{tag}"), after(&scenario, c)));
            }
        }
    }

    let mut comparison_rows = Vec::new();
    for sc in COMPARED {
        for c in CONTROLLERS {
            let of: Vec<&RunData> = runs.iter().filter(|d| d.scenario == sc && d.controller == c).collect();
            let col = |f: &dyn Fn(&RunData) -> f64| of.iter().map(|d| f(d)).collect::<Vec<_>>();
            let maxes = col(&|d| d.metrics.position_max_after);
            comparison_rows.push(format!(
                "| {sc} | {c} | {} | {:.3} / {:.3} | {} | {} | {:.2} |",
                pm(&col(&|d| d.metrics.position_rms_after), 1e3, 3),
                mean_sd(&maxes).0 * 1e3,
                max(maxes.iter().copied()) * 1e3,
                pm(&col(&|d| d.metrics.wrench_rms), 1.0, 2),
                pm(&col(&|d| d.metrics.wheel_energy), 1.0, 1),
                mean_sd(&col(&|d| d.metrics.saturation_fraction)).0 * 100.0,
            ));
        }
    }

    let ablation_rows: Vec<String> = VARIANTS
        .iter()
        .enumerate()
        .map(|(v, (name, _, _, _))| {
            let cell = |sc: &str, f: &dyn Fn(&RunData) -> f64| {
                let of: Vec<f64> = abl.iter().filter(|d| d.scenario == sc && d.controller == *name).map(f).collect();
                pm(&of, 1e3, 3)
            };
            format!(
                "| {name} | {} | {} | {} | {} | {} | {:.0} / {:.0} |",
                cell(ABLATED[0], &|d| d.first_rms),
                cell(ABLATED[0], &|d| d.metrics.position_rms_after),
                cell(ABLATED[1], &|d| d.first_rms),
                cell(ABLATED[1], &|d| d.metrics.position_rms_after),
                cell(ABLATED[2], &|d| d.metrics.position_rms_after),
                costs[v].0,
                costs[v].1,
            )
        })
        .collect();

    // `rbf` against `ct` per scenario: the mean over the seeds, and the seeds where each is ahead.
    let rms = |sc: &str, c: &str| -> Vec<(u64, f64)> {
        runs.iter()
            .filter(|d| d.scenario == sc && d.controller == c)
            .map(|d| (d.seed, d.metrics.position_rms_after))
            .collect()
    };
    let mut versus_rows = Vec::new();
    let mut at_or_below = 0;
    for sc in COMPARED {
        let (a, b) = (rms(sc, "rbf"), rms(sc, "ct"));
        let (ma, mb) = (
            mean_sd(&a.iter().map(|x| x.1).collect::<Vec<_>>()).0,
            mean_sd(&b.iter().map(|x| x.1).collect::<Vec<_>>()).0,
        );
        let ahead = a.iter().filter(|(s, x)| b.iter().any(|(t, y)| t == s && x <= y)).count();
        at_or_below += usize::from(ma <= mb);
        versus_rows.push(format!(
            "| {sc} | {} | {} | {:.2} | {ahead} of {} | {} |",
            mm(ma),
            mm(mb),
            ma / mb,
            a.len(),
            if ma <= mb { "yes" } else { "**no**" },
        ));
    }
    let abl_mean = |sc: &str, name: &str| {
        let of: Vec<f64> = abl
            .iter()
            .filter(|d| d.scenario == sc && d.controller == name)
            .map(|d| d.metrics.position_rms_after)
            .collect();
        mm(mean_sd(&of).0)
    };
    let ct_mean = |sc: &str| mm(mean_sd(&rms(sc, "ct").iter().map(|x| x.1).collect::<Vec<_>>()).0);

    let mut theorem_rows = Vec::new();
    for sc in COMPARED {
        for c in ["rbf", "rbf-paper"] {
            let of: Vec<&RunData> = runs.iter().filter(|d| d.scenario == sc && d.controller == c).collect();
            let ult: Vec<f64> = of.iter().map(|d| d.metrics.ultimate_s).collect();
            let b31: Vec<f64> = of.iter().filter_map(|d| d.metrics.theorem1.map(|t| t.bound)).collect();
            let b34: Vec<f64> = of.iter().filter_map(|d| d.eq34).collect();
            let holds = |b: &dyn Fn(&RunData) -> Option<f64>| {
                of.iter().filter(|d| b(d).is_some_and(|b| d.metrics.ultimate_s <= b)).count()
            };
            theorem_rows.push(format!(
                "| {sc} | {c} | {:.5} / {:.5} | {:.2} | {:.2} | {:.5} | {} of {} | {:.5} | {} of {} | {:.1} |",
                mean_sd(&ult).0,
                max(ult.iter().copied()),
                max(of.iter().map(|d| d.metrics.w_max)),
                max(of.iter().map(|d| d.d_max)),
                b31.iter().copied().fold(f64::INFINITY, f64::min),
                holds(&|d| d.metrics.theorem1.map(|t| t.bound)),
                of.len(),
                b34.iter().copied().fold(f64::INFINITY, f64::min),
                holds(&|d| d.eq34),
                of.len(),
                of.iter().filter_map(|d| d.eq34.map(|b| b / d.metrics.ultimate_s)).fold(f64::INFINITY, f64::min),
            ));
        }
    }

    let scaling_rows: Vec<String> = CONTROLLERS
        .iter()
        .map(|c| {
            let of: Vec<f64> = runs.iter().filter(|d| d.controller == *c).map(|d| d.duration / d.wall).collect();
            format!("| {c} | {:.0} | {:.0} |", mean_sd(&of).0, of.iter().copied().fold(f64::INFINITY, f64::min))
        })
        .collect();
    let included: Vec<&str> = included.iter().map(|t| t.trim_end()).collect();

    let plant = |k: &str| plant_values.iter().find(|(n, _)| n == k).map_or(String::new(), |(_, v)| v.clone());
    vec![
        ("four_walker_paper", plant("four_walker_paper")),
        ("four_walker_rbf", plant("four_walker_rbf")),
        ("four_plant_paper", plant("four_plant_paper")),
        ("four_plant_rbf", plant("four_plant_rbf")),
        ("five_walker_paper", plant("five_walker_paper")),
        ("five_walker_rbf", plant("five_walker_rbf")),
        ("five_plant_paper", plant("five_plant_paper")),
        ("five_plant_rbf", plant("five_plant_rbf")),
        ("versus_rows", versus_rows.join("\n")),
        ("versus_count", format!("{at_or_below} of {}", COMPARED.len())),
        ("fe_before", abl_mean(ABLATED[1], VARIANTS[3].0)),
        ("fe_no_coulomb", abl_mean(ABLATED[1], VARIANTS[1].0)),
        ("fe_thick", abl_mean(ABLATED[1], VARIANTS[2].0)),
        ("fe_now", abl_mean(ABLATED[1], VARIANTS[0].0)),
        ("fe_ct", ct_mean(ABLATED[1])),
        ("fig_four_before", abl_mean(ABLATED[0], VARIANTS[3].0)),
        ("fig_four_now", abl_mean(ABLATED[0], VARIANTS[0].0)),
        ("fig_four_ct", ct_mean(ABLATED[0])),
        ("ice_thick", abl_mean(ABLATED[2], VARIANTS[2].0)),
        ("ice_now", abl_mean(ABLATED[2], VARIANTS[0].0)),
        ("seeds", opts.seeds.to_string()),
        ("ablation_seeds", opts.ablation_seeds.to_string()),
        ("duration_flag", opts.duration.map_or(String::new(), |d| format!(" --duration {d}"))),
        ("out", opts.out.display().to_string()),
        ("dur", opts.duration.map_or("each scenario's duration".to_string(), |d| format!("{d} s per run"))),
        ("sections", opts.sections.display().to_string()),
        ("machine", machine()),
        ("load_start", load_start.to_string()),
        ("load_timing", load_timing.to_string()),
        ("runs_wall", format!("{runs_wall:.0}")),
        ("fraction_pct", format!("{:.0}", INITIAL_FRACTION * 100.0)),
        ("first_window", format!("{FIRST_WINDOW:.0}")),
        ("timing_rounds", opts.timing_rounds.to_string()),
        ("batch", BATCH.to_string()),
        ("warm", WARM.to_string()),
        ("threads", rayon::current_num_threads().to_string()),
        ("paper_rows", paper_rows.join("\n")),
        ("paper_figures", paper_figures.join("\n\n")),
        ("comparison_rows", comparison_rows.join("\n")),
        ("ablation_rows", ablation_rows.join("\n")),
        ("theorem_rows", theorem_rows.join("\n")),
        ("scaling_rows", scaling_rows.join("\n")),
        ("included", included.join("\n\n")),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_replaces_named_placeholders_once_and_leaves_the_rest() {
        let values = [("a", "x{b}y".to_string()), ("b", "B".to_string())];
        // A value is not searched again; unknown names, unclosed braces and non-names stay.
        assert_eq!(fill("<{a}|{b}|{c}|{B}|{ a}|{b", &values), "<x{b}y|B|{c}|{B}|{ a}|{b");
        assert_eq!(fill("{b}{b}", &values), "BB");
        assert_eq!(fill("", &values), "");
    }

    /// Runs of a tiny grid with made-up numbers (metrics of one short real run, edited), so
    /// that every table has rows and distinct values.
    fn sample() -> (Vec<RunData>, Vec<RunData>, Vec<RunData>) {
        let sc = Scenario::builtin("paper-fig4").unwrap();
        let run = omr_sim::run(&sc, "pd", &RunOptions { duration: Some(0.05), sample_rate: 0.0, ..Default::default() })
            .unwrap();
        let data = |scenario: &str, controller: &str, k: f64| {
            let mut metrics = run.metrics.clone();
            metrics.position_rms = 0.0123 * k;
            metrics.position_max = 0.0456 * k;
            metrics.position_rms_after = 0.0011 * k;
            metrics.position_max_after = 0.0022 * k;
            metrics.heading_rms_after = 0.00033 * k;
            metrics.ultimate_s = 0.004 * k;
            metrics.w_max = 3.5 * k;
            metrics.wrench_rms = 41.0 * k;
            metrics.wheel_energy = 120.0 * k;
            metrics.saturation_fraction = 0.01 * k;
            metrics.theorem1 = Some(omr_sim::Theorem1 {
                bound: 0.05 * k,
                w_max: 3.5 * k,
                zeta: 0.01,
                d_qmin: 10.0,
                kd_min: 100.0,
                holds: true,
            });
            RunData {
                scenario: scenario.to_string(),
                controller: controller.to_string(),
                seed: 1,
                metrics,
                first_rms: 0.02 * k,
                initial_error: 0.1414,
                envelope: 0.003 * k,
                settle: if k > 1.5 { None } else { Some(4.25 * k) },
                to_fraction: Some(1.5 * k),
                d_max: 4.0 * k,
                eq34: Some(0.06 * k),
                duration: 100.0,
                wall: 0.5 * k,
            }
        };
        let mut k = 1.0;
        let mut next = || {
            k += 0.0625;
            k
        };
        let paper = paper_scenarios()
            .unwrap()
            .iter()
            .flat_map(|s| PAPER_CONTROLLERS.iter().map(move |c| (s.name.clone(), c)))
            .map(|(s, c)| data(&s, c, next()))
            .collect();
        let mut runs = Vec::new();
        for s in COMPARED {
            for c in CONTROLLERS {
                for _ in 0..2 {
                    runs.push(data(s, c, next()));
                }
            }
        }
        let mut abl = Vec::new();
        for (name, _, _, _) in VARIANTS {
            for s in ABLATED {
                abl.push(data(s, name, next()));
            }
        }
        (paper, runs, abl)
    }

    #[test]
    fn every_placeholder_of_the_template_is_filled_and_every_value_used() {
        let (paper, runs, abl) = sample();
        let opts = ReportOptions::default();
        let costs = vec![(101.0, 150.0); VARIANTS.len()];
        let included = vec!["## A section\n\ntext {seeds}\n\n".to_string(), "## B\n".to_string()];
        let values = page_values(&opts, &paper, &runs, &abl, &costs, "1.0 2.0 3.0", "4.0 5.0 6.0", 42.0, &included);
        for (name, _) in &values {
            assert!(TEMPLATE.contains(&format!("{{{name}}}")), "the template does not use `{{{name}}}`");
        }
        let page = fill(TEMPLATE, &values);
        // Every `{name}` left is the included section's own text, written as it is.
        let left: Vec<&str> =
            page.match_indices('{').map(|(i, _)| &page[i..page[i..].find('}').unwrap() + i + 1]).collect();
        assert_eq!(left, ["{seeds}"], "placeholders left unfilled");
        assert!(page.ends_with("text {seeds}\n\n## B\n"), "{page}");
        assert!(page.starts_with("# Results\n\nGenerated by one command"));
    }
}
