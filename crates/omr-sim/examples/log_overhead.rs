//! What MCAP logging costs: wall time of the same run without a log, with the 100 Hz log
//! (encoded and written on the logger's thread, and all in the simulation's thread) and
//! with the full-rate log, the modes alternated in one process, the fastest of the repeats
//! per mode, and the median over the repeats of each repeat's wall over the unlogged run's
//! wall in the same repeat (robust to the machine's slow spells); the CPU time of the simulation's thread (the fastest repeat: what bounds the
//! wall time when the writer thread has a core of its own) and of the whole process (all
//! threads, mean of the repeats: the logging's total cost); and the log's size per
//! simulated minute. The figures of BENCHMARKS.md "MCAP log".
//!
//! `cargo run --release -p omr-sim --example log_overhead -- [scenario] [controller] [seconds] [repeats] [100hz-only]`
//! (default `paper-fig4 rbf 30 7`; a fifth argument runs the 100 Hz log alone, for a profiler).

use std::time::Instant;

use omr_sim::logging::{LogOptions, McapLogger};
use omr_sim::{RunOptions, Scenario, run, run_observed};

/// CPU time of this process so far (user + system, every thread, the finished ones
/// included), s, from /proc/self/stat; `None` where there is no such file.
fn cpu_time() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which may hold spaces) `(...)`: utime and stime are
    // the 12th and 13th, in clock ticks (USER_HZ, 100 on Linux).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// CPU time of the calling thread so far, s, from /proc/thread-self/schedstat (ns).
fn thread_cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("paper-fig4", String::as_str);
    let controller = args.get(1).map_or("rbf", String::as_str);
    let seconds: f64 = args.get(2).map_or(Ok(30.0), |s| s.parse())?;
    let repeats: usize = args.get(3).map_or(Ok(7), |s| s.parse())?;
    let sc = Scenario::builtin(name)?;
    let opts = RunOptions { duration: Some(seconds), ..RunOptions::default() };
    if args.get(4).is_some() {
        let path = std::env::temp_dir().join(format!("omr-log-profile-{}.mcap", std::process::id()));
        for _ in 0..repeats {
            let mut log = McapLogger::create(&path, &LogOptions::default())?;
            run_observed(&sc, controller, &opts, &mut log)?;
        }
        std::fs::remove_file(&path)?;
        return Ok(());
    }
    let dir = std::env::temp_dir().join(format!("omr-log-overhead-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let thread = LogOptions::default();
    let inline = LogOptions { writer_thread: false, ..LogOptions::default() };
    let full = LogOptions { rate: 0.0, ..LogOptions::default() };
    let modes: [(&str, Option<&LogOptions>); 4] = [
        ("no log", None),
        ("log 100 Hz, writer thread (default)", Some(&thread)),
        ("log 100 Hz, in the simulation's thread", Some(&inline)),
        ("log full rate, writer thread", Some(&full)),
    ];
    let mut walls = vec![f64::INFINITY; modes.len()];
    // Each repeat's wall per mode: the ratio to the unlogged run of the same repeat (seconds
    // apart) cancels the machine's slower and faster spells that the fastest-of figures
    // do not.
    let mut round_walls = vec![Vec::with_capacity(repeats); modes.len()];
    let mut cpus = vec![0.0; modes.len()];
    let mut sim_cpus = vec![f64::INFINITY; modes.len()];
    let mut sizes = vec![0u64; modes.len()];
    let reference = run(&sc, controller, &opts)?;
    for _ in 0..repeats {
        for (i, (_, log_opts)) in modes.iter().enumerate() {
            let c0 = cpu_time();
            let s0 = thread_cpu_time();
            let t0 = Instant::now();
            let r = match log_opts {
                None => run(&sc, controller, &opts)?,
                Some(o) => {
                    let path = dir.join("run.mcap");
                    let mut log = McapLogger::create(&path, o)?;
                    let r = run_observed(&sc, controller, &opts, &mut log)?;
                    sizes[i] = std::fs::metadata(&path)?.len();
                    r
                }
            };
            let wall = t0.elapsed().as_secs_f64();
            walls[i] = walls[i].min(wall);
            round_walls[i].push(wall);
            if let (Some(a), Some(b)) = (s0, thread_cpu_time()) {
                sim_cpus[i] = sim_cpus[i].min(b - a);
            }
            if let (Some(a), Some(b)) = (c0, cpu_time()) {
                cpus[i] += (b - a) / repeats as f64;
            }
            assert_eq!(r.metrics, reference.metrics, "a logged run must be the same run");
        }
    }
    println!("{name} with {controller}, {seconds} s simulated, {repeats} alternated repeats");
    println!(
        "(wall and the simulation's thread's CPU: the fastest repeat; median paired: of each repeat's wall over the unlogged run's of the same repeat; process CPU: all threads, mean per run, 10 ms ticks)\n"
    );
    println!(
        "| mode | wall | overhead | median paired overhead | simulation thread CPU | overhead | process CPU | overhead | log size | per simulated minute |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (i, (label, log_opts)) in modes.iter().enumerate() {
        let (size, per_min) = match log_opts {
            None => ("-".to_string(), "-".to_string()),
            Some(_) => (
                format!("{:.2} MB", sizes[i] as f64 / 1e6),
                format!("{:.2} MB", sizes[i] as f64 / 1e6 * 60.0 / seconds),
            ),
        };
        let mut paired: Vec<f64> = round_walls[i].iter().zip(&round_walls[0]).map(|(w, w0)| w / w0).collect();
        paired.sort_by(f64::total_cmp);
        let median = paired[paired.len() / 2];
        println!(
            "| {label} | {:.3} s | {:+.1} % | {:+.1} % | {:.3} s | {:+.1} % | {:.3} s | {:+.1} % | {size} | {per_min} |",
            walls[i],
            100.0 * (walls[i] / walls[0] - 1.0),
            100.0 * (median - 1.0),
            sim_cpus[i],
            100.0 * (sim_cpus[i] / sim_cpus[0] - 1.0),
            cpus[i],
            100.0 * (cpus[i] / cpus[0] - 1.0),
        );
    }
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}
