//! `omr-sim`: run a scenario (MCAP log, plots, metrics), compare controllers, list and show
//! the built-in scenarios. Exit codes: 0 success, 2 bad usage or bad scenario (the message
//! names the field or the path), 1 failure while running, 130 interrupted (Ctrl-C: the
//! run stops at the next step and its partial outputs are removed).

use std::io::{BufWriter, IsTerminal};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use omr_lab::compare;
use omr_lab::plots::{PlotOptions, write_plots};
use omr_lab::report::{self, ReportError, ReportOptions};
use omr_sim::output::{self, AtomicFile};
use omr_sim::scenario::{Override, builtin_source};
use omr_sim::{
    BUILTIN, CONTROLLERS, LogOptions, McapLogger, Metrics, Observer, Run, RunError, RunOptions, Scenario,
    ScenarioError, Simulation, run_observed,
};

#[derive(Debug, Parser)]
#[command(name = "omr-sim", version, about = "Simulated omni-directional robot under adaptive RBF-NN control")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one scenario: writes OUT/<name>/run.mcap, the PNG plots and metrics.json, prints the metrics.
    Run {
        /// A built-in scenario (see `omr-sim list`) or a scenario file (`*.toml`).
        scenario: String,
        /// Controller: rbf (default), rbf-paper, pd or ct.
        #[arg(long, default_value = "rbf")]
        controller: String,
        /// Seed of the disturbances and sensor noise, 0 to 2^64 - 1 (default: the scenario's).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_seed)]
        seed: Option<u64>,
        /// Run only this long, s (default: the scenario's duration).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_duration)]
        duration: Option<f64>,
        /// Output directory; the run goes to OUT/<scenario name>/.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// MCAP log rate in Hz, or `full` for every physics step.
        #[arg(long, default_value = "100", allow_hyphen_values = true, value_parser = parse_rate)]
        log_rate: f64,
        /// Change one value of the scenario: `KEY=VALUE`, the key dotted
        /// (`robot.ground.rolling_coulomb`, `controller.kd`), the value TOML (`0`,
        /// `[300,300,150]`, `"ice"`); repeatable, applied in order. An unknown key is
        /// refused (exit 2) with the keys it could have been.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
        set: Vec<Override>,
    },
    /// Run every scenario x controller x seed in parallel: table of mean and spread, CSV and JSON.
    Compare {
        /// Scenarios, comma-separated (built-in names or files; default: every built-in).
        #[arg(long, value_delimiter = ',')]
        scenarios: Vec<String>,
        /// Controllers, comma-separated (default: all).
        #[arg(long, value_delimiter = ',')]
        controllers: Vec<String>,
        /// Seeds per pair: the scenario's seed and the next N - 1.
        #[arg(long, default_value_t = 3, allow_hyphen_values = true, value_parser = count(1, 1000))]
        seeds: u64,
        /// Run only this long, s (default: each scenario's duration).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_duration)]
        duration: Option<f64>,
        /// Output directory for compare.csv, compare-runs.csv and compare.json.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Change one value of every scenario compared: `KEY=VALUE`, the key dotted
        /// (`robot.ground.rolling_coulomb`, `controller.kd`), the value TOML (`0`,
        /// `[300,300,150]`, `"ice"`); repeatable, applied in order. An unknown key is
        /// refused (exit 2) with the keys it could have been.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
        set: Vec<Override>,
    },
    /// Regenerate docs/results.md, its figures (docs/img/) and run data: the paper reproduced,
    /// the comparison, the ablation, the theorems measured, scaling (a few minutes on 2 cores).
    Report {
        /// Seeds per scenario x controller of the comparison.
        #[arg(long, default_value_t = 20, allow_hyphen_values = true, value_parser = count(1, 1000))]
        seeds: u64,
        /// Seeds per scenario x variant of the ablation.
        #[arg(long, default_value_t = 5, allow_hyphen_values = true, value_parser = count(1, 1000))]
        ablation_seeds: u64,
        /// Run only this long, s (default: each scenario's duration).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_duration)]
        duration: Option<f64>,
        /// Rounds of the interleaved step-cost timer of the ablation.
        #[arg(long, default_value_t = 2000, allow_hyphen_values = true, value_parser = count(1, 1_000_000))]
        timing_rounds: u64,
        /// Output directory: results.md, img/, results-data/.
        #[arg(long, default_value = "docs")]
        out: PathBuf,
        /// Directory of the included sections (scaling.md, fault-campaign.md, monte-carlo.md, drift-soak.md).
        #[arg(long, default_value = "docs/results")]
        sections: PathBuf,
    },
    /// Rewrite a log cut short (a killed run) into a complete, indexed MCAP file: every
    /// message of its readable prefix (up to its last complete chunk), with a summary.
    Recover {
        /// The cut log (e.g. `.run.mcap.partial-PID` of a killed run).
        input: PathBuf,
        /// Where to write the recovered log.
        output: PathBuf,
    },
    /// List the built-in scenarios.
    List,
    /// Print a scenario's TOML: a built-in's own text, or with `--set` (or for a file) the
    /// scenario as parsed, preset changes and overrides merged in.
    Show {
        /// A built-in scenario (see `omr-sim list`) or a scenario file (`*.toml`).
        scenario: String,
        /// Change one value of the scenario: `KEY=VALUE`, the key dotted
        /// (`robot.ground.rolling_coulomb`, `controller.kd`), the value TOML (`0`,
        /// `[300,300,150]`, `"ice"`); repeatable, applied in order. An unknown key is
        /// refused (exit 2) with the keys it could have been.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
        set: Vec<Override>,
    },
}

/// `--set KEY=VALUE` (clap names the flag in front of the message).
fn parse_override(s: &str) -> Result<Override, String> {
    Override::parse(s).map_err(|e| e.to_string())
}

fn parse_rate(s: &str) -> Result<f64, String> {
    if s.eq_ignore_ascii_case("full") {
        return Ok(0.0);
    }
    match s.parse::<f64>() {
        Ok(r) if r.is_finite() && r > 0.0 => Ok(r),
        _ => Err(format!("`{s}` is not a positive rate in Hz nor `full` (accepted: a finite rate > 0 Hz, or `full`)")),
    }
}

/// `--duration`: a finite, positive number of seconds (clap names the flag in front).
fn parse_duration(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(d) if d.is_finite() && d > 0.0 => Ok(d),
        _ => Err(format!("`{s}` is not a run duration (accepted: a positive, finite number of seconds)")),
    }
}

/// `--seed`: any 64-bit unsigned integer (clap names the flag in front of the message).
fn parse_seed(s: &str) -> Result<u64, String> {
    s.trim().parse::<u64>().map_err(|_| format!("`{s}` is not a seed (accepted: an integer from 0 to {})", u64::MAX))
}

/// A count flag accepting `lo..=hi` (clap names the flag in front of the message).
fn count(lo: u64, hi: u64) -> impl Fn(&str) -> Result<u64, String> + Clone + Send + Sync + 'static {
    move |s: &str| match s.trim().parse::<i128>() {
        Ok(n) if (lo as i128..=hi as i128).contains(&n) => Ok(n as u64),
        Ok(n) => Err(format!("{n} is out of range (accepted: an integer from {lo} to {hi})")),
        Err(_) => Err(format!("`{s}` is not an integer (accepted: an integer from {lo} to {hi})")),
    }
}

/// Set by Ctrl-C (SIGINT); the commands that poll it stop at the next step.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// The running command polls [`INTERRUPTED`]; otherwise Ctrl-C exits at once with 130.
static POLLED: AtomicBool = AtomicBool::new(false);

/// Exit code of an interrupted command (128 + SIGINT, what a shell reports).
const INTERRUPT_CODE: u8 = 130;

fn interrupted() -> Failure {
    Failure { code: INTERRUPT_CODE, message: "interrupted (Ctrl-C): stopped, partial outputs removed".into() }
}

/// Returns an error at the next step after Ctrl-C.
struct StopOnInterrupt;

impl Observer for StopOnInterrupt {
    fn step(&mut self, _sim: &Simulation<'_>) -> Result<(), RunError> {
        if INTERRUPTED.load(Ordering::Relaxed) { Err(RunError::output("(interrupted)", "Ctrl-C")) } else { Ok(()) }
    }
}

/// A failure and its exit code.
struct Failure {
    code: u8,
    message: String,
}

impl From<RunError> for Failure {
    fn from(e: RunError) -> Self {
        let code = match &e {
            RunError::Scenario(ScenarioError::Sim(_)) => 1,
            RunError::Scenario(_) => 2,
            _ => 1,
        };
        Self { code, message: e.to_string() }
    }
}

fn usage(message: String) -> Failure {
    Failure { code: 2, message }
}

fn failure(path: &Path, e: impl std::fmt::Display) -> Failure {
    Failure { code: 1, message: format!("cannot write `{}`: {e}", path.display()) }
}

/// An output refused or not written: 2 for a path that is not a regular file or a new
/// name (the user's), 1 for the file system's refusal.
fn out_failure(e: output::OutputError) -> Failure {
    let code = if matches!(e, output::OutputError::Io { .. }) { 1 } else { 2 };
    Failure { code, message: e.to_string() }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let _ = ctrlc::set_handler(|| {
        // A second Ctrl-C, or one in a command that does not poll: exit at once.
        if INTERRUPTED.swap(true, Ordering::SeqCst) || !POLLED.load(Ordering::SeqCst) {
            std::process::exit(i32::from(INTERRUPT_CODE));
        }
    });
    let res = match cli.command {
        Command::Run { scenario, controller, seed, duration, out, log_rate, set } => {
            cmd_run(&scenario, &set, &controller, seed, duration, &out, log_rate)
        }
        Command::Compare { scenarios, controllers, seeds, duration, out, set } => {
            cmd_compare(&scenarios, &set, &controllers, seeds, duration, &out)
        }
        Command::Report { seeds, ablation_seeds, duration, timing_rounds, out, sections } => {
            cmd_report(ReportOptions {
                out,
                sections,
                seeds,
                ablation_seeds,
                duration,
                timing_rounds: timing_rounds as usize,
                progress: std::io::stdout().is_terminal() && std::io::stderr().is_terminal(),
            })
        }
        Command::Recover { input, output } => cmd_recover(&input, &output),
        Command::List => {
            cmd_list();
            Ok(())
        }
        Command::Show { scenario, set } => cmd_show(&scenario, &set),
    };
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("omr-sim: error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

/// A built-in name, or a path to a TOML file (anything ending in `.toml` or naming a file),
/// with the `--set` overrides applied.
fn load(arg: &str, set: &[Override]) -> Result<Scenario, Failure> {
    let path = Path::new(arg);
    if arg.ends_with(".toml") || path.is_file() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| usage(format!("cannot read scenario file `{}`: {e}", path.display())))?;
        Scenario::from_toml_with(&text, set).map_err(|e| usage(format!("{}: {}", path.display(), set_message(e))))
    } else {
        let text = builtin_source(arg).ok_or_else(|| usage(ScenarioError::UnknownScenario(arg.into()).to_string()))?;
        Scenario::from_toml_with(text, set).map_err(|e| usage(set_message(e)))
    }
}

/// A refused override, named as the flag the user typed.
fn set_message(e: ScenarioError) -> String {
    match e {
        ScenarioError::Override { key, message } => format!("--set {key}: {message}"),
        e => e.to_string(),
    }
}

fn cmd_show(arg: &str, set: &[Override]) -> Result<(), Failure> {
    match builtin_source(arg) {
        // A built-in as written, comments and all.
        Some(text) if set.is_empty() => print!("{text}"),
        _ => {
            let sc = load(arg, set)?;
            print!("{}", sc.to_toml().map_err(|e| Failure { code: 1, message: e.to_string() })?);
        }
    }
    Ok(())
}

fn check_controller(name: &str) -> Result<(), Failure> {
    if CONTROLLERS.contains(&name) {
        Ok(())
    } else {
        Err(usage(ScenarioError::UnknownController(name.to_string()).to_string()))
    }
}

/// `--duration`, checked before anything is written.
fn check_duration(duration: Option<f64>) -> Result<(), Failure> {
    match duration {
        Some(d) if !(d.is_finite() && d > 0.0) => {
            Err(usage(format!("invalid `--duration` {d}: the run duration must be positive (s)")))
        }
        _ => Ok(()),
    }
}

/// A progress bar when both stdout and stderr are terminals, hidden otherwise.
fn bar(len: u64, what: &str) -> ProgressBar {
    if !(std::io::stdout().is_terminal() && std::io::stderr().is_terminal()) {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    let style = ProgressStyle::with_template("{msg} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    b.set_style(style);
    b.set_message(what.to_string());
    b
}

/// Advances a progress bar with the simulated steps.
struct Progress(ProgressBar);

impl Observer for Progress {
    fn step(&mut self, sim: &Simulation<'_>) -> Result<(), RunError> {
        let k = sim.record().step;
        if k % 1000 == 0 || k == sim.total_steps() {
            self.0.set_position(k);
        }
        Ok(())
    }
    fn finish(&mut self, _run: &Run) -> Result<(), RunError> {
        self.0.finish_and_clear();
        Ok(())
    }
}

/// `metrics.json`: the run without its series.
#[derive(Serialize)]
struct RunSummary<'a> {
    scenario: &'a str,
    controller: &'a str,
    seed: u64,
    dt: f64,
    control_dt: f64,
    duration: f64,
    wall_time_s: f64,
    metrics: &'a Metrics,
}

fn cmd_run(
    arg: &str,
    set: &[Override],
    controller: &str,
    seed: Option<u64>,
    duration: Option<f64>,
    out: &Path,
    log_rate: f64,
) -> Result<(), Failure> {
    let sc = load(arg, set)?;
    check_controller(controller)?;
    let log_opts = LogOptions { rate: log_rate, ..LogOptions::default() };
    log_opts.validate()?;
    check_duration(duration)?;
    let opts = RunOptions { seed, duration, ..RunOptions::default() };
    // `name` is a plain file-name component (checked by the scenario parser): the run stays
    // inside `out`.
    let dir = out.join(&sc.name);
    let existed = dir.is_dir();
    std::fs::create_dir_all(&dir).map_err(|e| failure(&dir, e))?;
    let remove_new_dir = || {
        if !existed {
            let _ = std::fs::remove_dir(&dir);
        }
    };
    let mcap = dir.join("run.mcap");
    // Every output checked before the run (a FIFO, a directory... is refused at once).
    let mut outputs = vec![mcap.clone(), dir.join("metrics.json")];
    outputs.extend(omr_lab::plots::PLOTS.iter().map(|p| dir.join(p)));
    if let Some(e) = outputs.iter().find_map(|p| output::resolve(p, "--out").err()) {
        remove_new_dir();
        return Err(out_failure(e));
    }
    let res = (|| {
        let log_file = AtomicFile::create(&mcap, "--out").map_err(out_failure)?;
        let sink = BufWriter::new(log_file.try_clone().map_err(out_failure)?);
        let logger = McapLogger::with_writer(sink, &mcap, &log_opts)?;
        let steps = match duration {
            Some(d) if d.is_finite() && d > 0.0 => (d.min(sc.duration) / sc.dt).round() as u64,
            _ => sc.steps(),
        };
        let mut obs = (logger, (StopOnInterrupt, Progress(bar(steps.max(1), &format!("{} / {controller}", sc.name)))));
        let t0 = Instant::now();
        POLLED.store(true, Ordering::SeqCst);
        let run = run_observed(&sc, controller, &opts, &mut obs);
        POLLED.store(false, Ordering::SeqCst);
        // The logger finishes its file (a failed run's too), then the file is renamed onto
        // `run.mcap`, or removed after Ctrl-C.
        drop(obs);
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Err(interrupted());
        }
        let committed = log_file.commit().map_err(out_failure);
        let run = run?;
        committed?;
        Ok((run, t0.elapsed().as_secs_f64()))
    })();
    let (run, wall) = match res {
        Ok(r) => r,
        Err(f) => {
            remove_new_dir();
            return Err(f);
        }
    };
    let plots = write_plots(&run, &dir, &PlotOptions::default())?;
    let metrics_path = dir.join("metrics.json");
    let summary = RunSummary {
        scenario: &run.scenario,
        controller: &run.controller,
        seed: run.seed,
        dt: run.dt,
        control_dt: run.control_dt,
        duration: run.duration,
        wall_time_s: wall,
        metrics: &run.metrics,
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| failure(&metrics_path, e))?;
    output::write(&metrics_path, "--out", (json + "\n").as_bytes()).map_err(out_failure)?;
    print_run(&run, wall);
    println!("\nwrote:");
    println!("  {}", mcap.display());
    for p in plots.iter().chain([&metrics_path]) {
        println!("  {}", p.display());
    }
    Ok(())
}

fn print_run(run: &Run, wall: f64) {
    let m = &run.metrics;
    println!(
        "{} with {}, seed {}: {} s simulated (dt {} s, control every {} s) in {:.2} s",
        run.scenario, run.controller, run.seed, run.duration, run.dt, run.control_dt, wall
    );
    println!("\n| metric | value |\n|---|---|");
    let rows: [(&str, String); 13] = [
        ("position RMS", format!("{:.3} mm", m.position_rms * 1e3)),
        ("position max", format!("{:.3} mm", m.position_max * 1e3)),
        ("position RMS after transient", format!("{:.3} mm (t >= {} s)", m.position_rms_after * 1e3, m.transient)),
        ("position max after transient", format!("{:.3} mm", m.position_max_after * 1e3)),
        ("heading RMS after transient", format!("{:.3} mrad", m.heading_rms_after * 1e3)),
        ("wrench RMS", format!("{:.2}", m.wrench_rms)),
        ("wheel energy", format!("{:.1} J", m.wheel_energy)),
        ("saturated / slipping", format!("{:.3} / {:.3} of steps", m.saturation_fraction, m.slip_fraction)),
        ("final ||W||_F (max)", format!("{:.3} ({:.3})", m.final_w_norm, m.w_max)),
        ("awake neurons (min)", format!("{} of {} ({})", m.awake, m.neurons, m.awake_min)),
        ("ultimate ||s||", format!("{:.5}", m.ultimate_s)),
        (
            "theorem 1 bound (eq. 31)",
            m.theorem1.map_or("-".to_string(), |t| {
                format!("{:.5} ({})", t.bound, if t.holds { "holds" } else { "exceeded" })
            }),
        ),
        ("refused control steps", m.rejected_steps.to_string()),
    ];
    for (k, v) in rows {
        println!("| {k} | {v} |");
    }
}

fn cmd_report(opts: ReportOptions) -> Result<(), Failure> {
    check_duration(opts.duration)?;
    let t0 = Instant::now();
    let written = report::generate(&opts).map_err(|e| match e {
        ReportError::Run(e) => Failure::from(e),
        e @ ReportError::Option { .. } => usage(e.to_string()),
        e => Failure { code: 2, message: e.to_string() },
    })?;
    println!("report generated in {:.1} s; wrote:", t0.elapsed().as_secs_f64());
    for p in written {
        println!("  {}", p.display());
    }
    Ok(())
}

fn cmd_recover(input: &Path, out: &Path) -> Result<(), Failure> {
    let bytes = std::fs::read(input).map_err(|e| usage(format!("`IN`: cannot read `{}`: {e}", input.display())))?;
    let file = AtomicFile::create(out, "OUT").map_err(out_failure)?;
    let sink = BufWriter::new(file.try_clone().map_err(out_failure)?);
    let done = omr_sim::recover::recover(&bytes, sink).map_err(|e| match e {
        e @ omr_sim::recover::RecoverError::NotMcap(_) => usage(format!("{e} (`{}`)", input.display())),
        e => failure(out, e),
    })?;
    let written = file.commit().map_err(out_failure)?;
    println!(
        "recovered {} messages on {} channels ({} metadata, {} attachments){}, {}; wrote {}",
        done.messages,
        done.channels,
        done.metadata,
        done.attachments,
        done.last_log_time.map_or(String::new(), |t| format!(" up to log time {:.3} s", t as f64 * 1e-9)),
        if done.truncated { "the input was cut short" } else { "the input was complete" },
        written.display()
    );
    Ok(())
}

fn cmd_list() {
    println!("| scenario | duration | description |\n|---|---|---|");
    for name in BUILTIN {
        match Scenario::builtin(name) {
            Ok(sc) => println!("| {name} | {} s | {} |", sc.duration, sc.description.trim().replace('\n', " ")),
            Err(e) => println!("| {name} | - | (does not load: {e}) |"),
        }
    }
}

/// What `compare` aggregates: name, unit of the printed table and its factor from SI.
const COLUMNS: [(&str, &str, f64); 9] = [
    ("position_rms", "mm", 1e3),
    ("position_rms_after", "mm", 1e3),
    ("position_max_after", "mm", 1e3),
    ("heading_rms_after", "mrad", 1e3),
    ("wrench_rms", "", 1.0),
    ("saturation_fraction", "", 1.0),
    ("final_w_norm", "", 1.0),
    ("ultimate_s", "", 1.0),
    ("wall_time", "s", 1.0),
];

fn column(m: &Metrics, wall: f64, k: usize) -> f64 {
    match k {
        0 => m.position_rms,
        1 => m.position_rms_after,
        2 => m.position_max_after,
        3 => m.heading_rms_after,
        4 => m.wrench_rms,
        5 => m.saturation_fraction,
        6 => m.final_w_norm,
        7 => m.ultimate_s,
        _ => wall,
    }
}

#[derive(Serialize)]
struct CompareRun {
    scenario: String,
    controller: String,
    seed: u64,
    wall_time_s: f64,
    metrics: Metrics,
}

#[derive(Serialize)]
struct CompareRow {
    scenario: String,
    controller: String,
    runs: usize,
    /// Per column: (name, mean, sample standard deviation), in SI units.
    stats: Vec<(String, f64, f64)>,
}

fn cmd_compare(
    scenarios: &[String],
    set: &[Override],
    controllers: &[String],
    seeds: u64,
    duration: Option<f64>,
    out: &Path,
) -> Result<(), Failure> {
    let names: Vec<String> =
        if scenarios.is_empty() { BUILTIN.iter().map(|s| s.to_string()).collect() } else { scenarios.to_vec() };
    let ctrls: Vec<String> =
        if controllers.is_empty() { CONTROLLERS.iter().map(|s| s.to_string()).collect() } else { controllers.to_vec() };
    let mut loaded = Vec::new();
    for n in &names {
        loaded.push(load(n, set)?);
    }
    for c in &ctrls {
        check_controller(c)?;
    }
    check_duration(duration)?;
    let grid = compare::grid(&loaded, &ctrls, seeds);
    let pb = bar(grid.len() as u64, "compare");
    let t0 = Instant::now();
    // Series are not recorded (sample rate 0): compare needs the metrics only.
    POLLED.store(true, Ordering::SeqCst);
    let runs = compare::run_grid(&grid, |cell| {
        let t = Instant::now();
        let opts = RunOptions { seed: Some(cell.seed), duration, sample_rate: 0.0 };
        let r = run_observed(cell.scenario, cell.controller, &opts, &mut StopOnInterrupt)?;
        pb.inc(1);
        Ok::<_, RunError>(CompareRun {
            scenario: cell.scenario.name.clone(),
            controller: cell.controller.to_string(),
            seed: cell.seed,
            wall_time_s: t.elapsed().as_secs_f64(),
            metrics: r.metrics,
        })
    });
    POLLED.store(false, Ordering::SeqCst);
    if INTERRUPTED.load(Ordering::SeqCst) {
        pb.finish_and_clear();
        return Err(interrupted());
    }
    let runs: Vec<CompareRun> = runs?;
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();

    let mut rows = Vec::new();
    for sc in &loaded {
        for c in &ctrls {
            let of: Vec<&CompareRun> = runs.iter().filter(|r| r.scenario == sc.name && &r.controller == c).collect();
            let stats = COLUMNS
                .iter()
                .enumerate()
                .map(|(k, (name, _, _))| {
                    let v: Vec<f64> = of.iter().map(|r| column(&r.metrics, r.wall_time_s, k)).collect();
                    let (m, s) = compare::mean_sd(&v);
                    (name.to_string(), m, s)
                })
                .collect();
            rows.push(CompareRow { scenario: sc.name.clone(), controller: c.clone(), runs: of.len(), stats });
        }
    }

    println!(
        "{} runs ({} scenarios x {} controllers x {seeds} seeds) in {wall:.2} s; mean ± sample sd over seeds\n",
        runs.len(),
        loaded.len(),
        ctrls.len()
    );
    let head: Vec<String> =
        COLUMNS.iter().map(|(n, u, _)| if u.is_empty() { n.to_string() } else { format!("{n} [{u}]") }).collect();
    println!("| scenario | controller | runs | {} |", head.join(" | "));
    println!("|---|---|---|{}|", vec!["---"; COLUMNS.len()].join("|"));
    for r in &rows {
        let cells: Vec<String> =
            r.stats.iter().zip(COLUMNS).map(|((_, m, s), (_, _, k))| format!("{:.4} ± {:.4}", m * k, s * k)).collect();
        println!("| {} | {} | {} | {} |", r.scenario, r.controller, r.runs, cells.join(" | "));
    }

    std::fs::create_dir_all(out).map_err(|e| failure(out, e))?;
    let csv_path = out.join("compare.csv");
    let mut csv = String::from("scenario,controller,runs");
    for (n, _, _) in COLUMNS {
        csv.push_str(&format!(",{n}_mean,{n}_sd"));
    }
    csv.push('\n');
    for r in &rows {
        csv.push_str(&format!("{},{},{}", r.scenario, r.controller, r.runs));
        for (_, m, s) in &r.stats {
            csv.push_str(&format!(",{m:e},{s:e}"));
        }
        csv.push('\n');
    }
    output::write(&csv_path, "--out", csv.as_bytes()).map_err(out_failure)?;
    let runs_path = out.join("compare-runs.csv");
    let mut csv = String::from("scenario,controller,seed");
    for (n, _, _) in COLUMNS {
        csv.push_str(&format!(",{n}"));
    }
    csv.push('\n');
    for r in &runs {
        csv.push_str(&format!("{},{},{}", r.scenario, r.controller, r.seed));
        for k in 0..COLUMNS.len() {
            csv.push_str(&format!(",{:e}", column(&r.metrics, r.wall_time_s, k)));
        }
        csv.push('\n');
    }
    output::write(&runs_path, "--out", csv.as_bytes()).map_err(out_failure)?;
    let json_path = out.join("compare.json");
    let json = serde_json::to_string_pretty(&serde_json::json!({ "summary": rows, "runs": runs }))
        .map_err(|e| failure(&json_path, e))?;
    output::write(&json_path, "--out", (json + "\n").as_bytes()).map_err(out_failure)?;
    println!("\nwrote:\n  {}\n  {}\n  {}", csv_path.display(), runs_path.display(), json_path.display());
    Ok(())
}
