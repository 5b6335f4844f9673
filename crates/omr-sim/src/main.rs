//! `omr-sim`: run a scenario (MCAP log, plots, metrics), compare controllers, list and show
//! the built-in scenarios. Exit codes: 0 success, 2 bad usage or bad scenario (the message
//! names the field or the path), 1 failure while running.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use omr_sim::compare;
use omr_sim::plots::{PlotOptions, write_plots};
use omr_sim::report::{self, ReportError, ReportOptions};
use omr_sim::scenario::builtin_source;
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
        /// Seed of the disturbances and sensor noise (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// Run only this long, s (default: the scenario's duration).
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Output directory; the run goes to OUT/<scenario name>/.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// MCAP log rate in Hz, or `full` for every physics step.
        #[arg(long, default_value = "100", value_parser = parse_rate)]
        log_rate: f64,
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
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=1000))]
        seeds: u64,
        /// Run only this long, s (default: each scenario's duration).
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Output directory for compare.csv, compare-runs.csv and compare.json.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
    /// Regenerate docs/results.md, its figures (docs/img/) and run data: the paper reproduced,
    /// the comparison, the ablation, the theorems measured, scaling (a few minutes on 2 cores).
    Report {
        /// Seeds per scenario x controller of the comparison.
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=1000))]
        seeds: u64,
        /// Seeds per scenario x variant of the ablation.
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=1000))]
        ablation_seeds: u64,
        /// Run only this long, s (default: each scenario's duration).
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Rounds of the interleaved step-cost timer of the ablation.
        #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
        timing_rounds: u64,
        /// Output directory: results.md, img/, results-data/.
        #[arg(long, default_value = "docs")]
        out: PathBuf,
        /// Directory of the included sections (scaling.md, fault-campaign.md, monte-carlo.md, drift-soak.md).
        #[arg(long, default_value = "docs/results")]
        sections: PathBuf,
    },
    /// List the built-in scenarios.
    List,
    /// Print a built-in scenario's TOML.
    Show {
        /// A built-in scenario name.
        scenario: String,
    },
}

fn parse_rate(s: &str) -> Result<f64, String> {
    if s.eq_ignore_ascii_case("full") {
        return Ok(0.0);
    }
    match s.parse::<f64>() {
        Ok(r) if r.is_finite() && r > 0.0 => Ok(r),
        _ => Err(format!("`{s}` is not a positive rate in Hz nor `full`")),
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let res = match cli.command {
        Command::Run { scenario, controller, seed, duration, out, log_rate } => {
            cmd_run(&scenario, &controller, seed, duration, &out, log_rate)
        }
        Command::Compare { scenarios, controllers, seeds, duration, out } => {
            cmd_compare(&scenarios, &controllers, seeds, duration, &out)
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
        Command::List => {
            cmd_list();
            Ok(())
        }
        Command::Show { scenario } => match builtin_source(&scenario) {
            Some(text) => {
                print!("{text}");
                Ok(())
            }
            None => Err(usage(ScenarioError::UnknownScenario(scenario).to_string())),
        },
    };
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("omr-sim: error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

/// A built-in name, or a path to a TOML file (anything ending in `.toml` or naming a file).
fn load(arg: &str) -> Result<Scenario, Failure> {
    let path = Path::new(arg);
    if arg.ends_with(".toml") || path.is_file() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| usage(format!("cannot read scenario file `{}`: {e}", path.display())))?;
        Scenario::from_toml(&text).map_err(|e| usage(format!("{}: {e}", path.display())))
    } else {
        Scenario::builtin(arg).map_err(|e| usage(e.to_string()))
    }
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
    controller: &str,
    seed: Option<u64>,
    duration: Option<f64>,
    out: &Path,
    log_rate: f64,
) -> Result<(), Failure> {
    let sc = load(arg)?;
    check_controller(controller)?;
    let log_opts = LogOptions { rate: log_rate, ..LogOptions::default() };
    log_opts.validate()?;
    check_duration(duration)?;
    let opts = RunOptions { seed, duration, ..RunOptions::default() };
    let dir = out.join(&sc.name);
    std::fs::create_dir_all(&dir).map_err(|e| failure(&dir, e))?;
    let mcap = dir.join("run.mcap");
    let logger = McapLogger::create(&mcap, &log_opts)?;
    let steps = match duration {
        Some(d) if d.is_finite() && d > 0.0 => (d.min(sc.duration) / sc.dt).round() as u64,
        _ => sc.steps(),
    };
    let mut obs = (logger, Progress(bar(steps.max(1), &format!("{} / {controller}", sc.name))));
    let t0 = Instant::now();
    let run = run_observed(&sc, controller, &opts, &mut obs)?;
    let wall = t0.elapsed().as_secs_f64();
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
    std::fs::write(&metrics_path, json + "\n").map_err(|e| failure(&metrics_path, e))?;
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
        loaded.push(load(n)?);
    }
    for c in &ctrls {
        check_controller(c)?;
    }
    check_duration(duration)?;
    let grid = compare::grid(&loaded, &ctrls, seeds);
    let pb = bar(grid.len() as u64, "compare");
    let t0 = Instant::now();
    // Series are not recorded (sample rate 0): compare needs the metrics only.
    let runs: Vec<CompareRun> = compare::run_grid(&grid, |cell| {
        let t = Instant::now();
        let opts = RunOptions { seed: Some(cell.seed), duration, sample_rate: 0.0 };
        let r = omr_sim::run(cell.scenario, cell.controller, &opts)?;
        pb.inc(1);
        Ok::<_, RunError>(CompareRun {
            scenario: cell.scenario.name.clone(),
            controller: cell.controller.to_string(),
            seed: cell.seed,
            wall_time_s: t.elapsed().as_secs_f64(),
            metrics: r.metrics,
        })
    })?;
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
    std::fs::write(&csv_path, csv).map_err(|e| failure(&csv_path, e))?;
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
    std::fs::write(&runs_path, csv).map_err(|e| failure(&runs_path, e))?;
    let json_path = out.join("compare.json");
    let json = serde_json::to_string_pretty(&serde_json::json!({ "summary": rows, "runs": runs }))
        .map_err(|e| failure(&json_path, e))?;
    std::fs::write(&json_path, json + "\n").map_err(|e| failure(&json_path, e))?;
    println!("\nwrote:\n  {}\n  {}\n  {}", csv_path.display(), runs_path.display(), json_path.display());
    Ok(())
}
