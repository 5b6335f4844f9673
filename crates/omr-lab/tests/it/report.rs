//! `omr-sim report` end to end on a tiny grid (2 seeds, 12 s runs): the page has its
//! sections, its figures exist, the included sections are there verbatim, and the numbers
//! of its tables match a recomputation here from the runs' recorded series (every physics
//! step), not from anything the generator wrote. Bad options fail with exit code 2 before
//! anything is written.

use std::path::{Path, PathBuf};
use std::process::Command;

use omr_sim::controllers::Context;
use omr_sim::controllers::rbf::Rbf;
use omr_sim::{RigidModel, Run, RunOptions, Scenario};

const DURATION: f64 = 12.0;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_omr-sim"))
}

fn sections() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/results")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("omr-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A run of `scenario` recorded at every physics step.
fn full(sc: &Scenario, controller: &str, seed: u64) -> Run {
    let opts = RunOptions { seed: Some(seed), duration: Some(DURATION), sample_rate: 1.0 / sc.dt };
    omr_sim::run(sc, controller, &opts).unwrap()
}

/// Position errors of the series (the first sample is `t = 0`).
fn errors(run: &Run) -> Vec<(f64, f64)> {
    let s = &run.series;
    s.t.iter().zip(s.q.iter().zip(&s.q_d)).map(|(t, (q, d))| (*t, (d[0] - q[0]).hypot(d[1] - q[1]))).collect()
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n as f64).sqrt()
}

fn transient(sc: &Scenario) -> f64 {
    sc.transient.filter(|t| *t < DURATION).unwrap_or(0.1 * DURATION)
}

/// The recomputed tracking numbers of one run.
struct Recomputed {
    rms: f64,
    max: f64,
    rms_after: f64,
    max_after: f64,
    first_rms: f64,
    settle: f64,
    envelope: f64,
    to_fraction: f64,
    wrench_rms: f64,
    ultimate: f64,
    w_max: f64,
    d_max: f64,
}

fn recompute(sc: &Scenario, run: &Run) -> Recomputed {
    let e = errors(run);
    let steps = &e[1..];
    let tr = transient(sc);
    let envelope = steps[steps.len() / 2..].iter().map(|p| p.1).fold(0.0, f64::max);
    let last_above = steps.iter().rposition(|(_, x)| *x > envelope).expect("starts off the reference");
    let to_fraction = steps.iter().find(|(_, x)| *x <= 0.1 * e[0].1).map_or(f64::NAN, |p| p.0);
    let s = &run.series;
    Recomputed {
        rms: rms(steps.iter().map(|p| p.1)),
        max: steps.iter().map(|p| p.1).fold(0.0, f64::max),
        rms_after: rms(steps.iter().filter(|p| p.0 >= tr).map(|p| p.1)),
        max_after: steps.iter().filter(|p| p.0 >= tr).map(|p| p.1).fold(0.0, f64::max),
        first_rms: rms(steps.iter().filter(|p| p.0 < 10.0).map(|p| p.1)),
        settle: steps[last_above].0,
        envelope,
        to_fraction,
        wrench_rms: rms(s.tau[1..].iter().map(|t| (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt())),
        ultimate: s.t.iter().zip(&s.s_norm).filter(|(t, _)| **t >= 0.9 * DURATION).map(|p| *p.1).fold(0.0, f64::max),
        w_max: s.w_norm.iter().copied().fold(0.0, f64::max),
        d_max: s.disturbance.iter().map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()).fold(0.0, f64::max),
    }
}

/// The page's section whose heading starts with `title`.
fn section<'a>(page: &'a str, title: &str) -> &'a str {
    let start = page.find(&format!("\n## {title}")).unwrap_or_else(|| panic!("section `{title}` in the page"));
    let rest = &page[start + 1..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |i| i + 3);
    &rest[..end]
}

/// The cells of the table row of `section` starting with `key` cells.
fn row(section: &str, key: &[&str]) -> Vec<String> {
    section
        .lines()
        .map(|l| l.trim().trim_matches('|').split('|').map(|c| c.trim().to_string()).collect::<Vec<_>>())
        .find(|cells| cells.len() > key.len() && cells.iter().zip(key).all(|(c, k)| c == k))
        .unwrap_or_else(|| panic!("a row {key:?} in\n{section}"))
}

/// The numbers of a cell, in order ("1.234 ± 0.005", "3.1 / 4.2", "0.9 s (7.071 mm)").
fn nums(cell: &str) -> Vec<f64> {
    cell.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter_map(|t| t.parse::<f64>().ok())
        .collect()
}

/// `printed` (with `decimals` decimals) is `value` rounded.
fn check(what: &str, printed: f64, value: f64, decimals: i32) {
    let tol = 0.5 * 10f64.powi(-decimals) * 1.001 + 1e-12;
    assert!((printed - value).abs() <= tol, "{what}: the page says {printed}, recomputed {value}");
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt())
}

#[test]
fn report_on_a_tiny_grid() {
    let out = tmp("tiny");
    let o = bin()
        .args(["report", "--seeds", "2", "--ablation-seeds", "1", "--duration", "12", "--timing-rounds", "20"])
        .arg("--out")
        .arg(&out)
        .arg("--sections")
        .arg(sections())
        .output()
        .unwrap();
    assert!(o.status.success(), "report failed: {}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(page.contains("cargo run --release -p omr-lab -- report"), "the command is at the top");

    // Sections, figures, included files.
    for title in [
        "The paper, reproduced",
        "Comparison",
        "Ablation",
        "Learning against the model",
        "The theorems, measured",
        "Scaling",
    ] {
        section(&page, title);
    }
    for name in ["scaling.md", "fault-campaign.md", "monte-carlo.md", "drift-soak.md", "fuzzing.md"] {
        let text = std::fs::read_to_string(sections().join(name)).unwrap();
        assert!(page.contains(text.trim_end()), "{name} is included verbatim");
    }
    for title in ["Fault campaign", "Monte Carlo", "Drift soak"] {
        section(&page, title);
    }
    // Each paper figure on the walker and on the paper's own plant (`-paper-plant`).
    for sc in ["paper-fig4", "paper-fig5", "paper-fig4-paper-plant", "paper-fig5-paper-plant"] {
        for plot in ["rbf-paper-path", "rbf-paper-errors", "rbf-path", "rbf-errors"] {
            let f = format!("img/{sc}-{plot}.png");
            assert!(page.contains(&format!("]({f})")), "the page shows {f}");
            let bytes = std::fs::read(out.join(&f)).unwrap();
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{f} is a PNG");
        }
    }
    let csv = std::fs::read_to_string(out.join("results-data/runs.csv")).unwrap();
    // Header, the paper's 2 figures x 2 plants x 2 controllers, the comparison (8 built-ins x
    // 4 controllers x 2 seeds), the ablation (8 variants x 3 scenarios x 1 seed).
    assert_eq!(csv.lines().count(), 1 + 8 + 8 * 4 * 2 + 8 * 3, "one row per run");

    // The paper's table: each scenario's seed.
    let paper = section(&page, "The paper, reproduced");
    for name in ["paper-fig4", "paper-fig5"] {
        let sc = Scenario::builtin(name).unwrap();
        let r = recompute(&sc, &full(&sc, "rbf", sc.seed));
        let c = row(paper, &[name, "rbf"]);
        check("RMS", nums(&c[2])[0], r.rms * 1e3, 3);
        check("max", nums(&c[3])[0], r.max * 1e3, 3);
        check("RMS after", nums(&c[4])[0], r.rms_after * 1e3, 3);
        check("max after", nums(&c[5])[0], r.max_after * 1e3, 3);
        let t = nums(&c[7]);
        check("transient length", t[0], r.settle, 3);
        check("envelope", t[1], r.envelope * 1e3, 3);
        check("to 10 %", nums(&c[8])[0], r.to_fraction, 3);
        check("ultimate s", nums(&c[9])[0], r.ultimate, 5);
        // rbf-paper's row, two of its numbers (the same code path).
        let rp = recompute(&sc, &full(&sc, "rbf-paper", sc.seed));
        let c = row(paper, &[name, "rbf-paper"]);
        check("rbf-paper RMS after", nums(&c[4])[0], rp.rms_after * 1e3, 3);
        check("rbf-paper transient length", nums(&c[7])[0], rp.settle, 3);
    }

    // The paper's own plant: the scenario rebuilt here with the walker's Coulomb rolling
    // resistance set to zero, its rbf-paper row and the paragraph's number.
    for (name, fig) in [("paper-fig4", "fig. 4"), ("paper-fig5", "fig. 5")] {
        let mut sc = Scenario::builtin(name).unwrap();
        let mut robot = omr_sim::Robot::walker();
        robot.ground.rolling_coulomb = 0.0;
        sc.robot = omr_sim::scenario::RobotSpec::Inline(Box::new(robot));
        let rp = recompute(&sc, &full(&sc, "rbf-paper", sc.seed));
        let plant = format!("{name}-paper-plant");
        let c = row(paper, &[&plant, "rbf-paper"]);
        check("paper plant rbf-paper RMS after", nums(&c[4])[0], rp.rms_after * 1e3, 3);
        let para = page.split("What the plant changes.").nth(1).expect("the paragraph on the plants");
        let at = para.find(&format!("{fig} to ")).unwrap_or_else(|| panic!("{fig} in the paragraph"));
        let said = nums(&para[at + fig.len() + 4..])[0];
        check("paper plant paragraph", said, rp.rms_after * 1e3, 3);
    }

    // Comparison and theorems: two cells, both seeds, aggregated here.
    let cmp = section(&page, "Comparison");
    let thm = section(&page, "The theorems, measured");
    for (name, ctrl) in [("paper-fig5", "pd"), ("ice-patch", "rbf"), ("paper-fig4", "rbf-paper")] {
        let sc = Scenario::builtin(name).unwrap();
        let rs: Vec<Recomputed> = (0..2).map(|i| recompute(&sc, &full(&sc, ctrl, sc.seed + i))).collect();
        let c = row(cmp, &[name, ctrl]);
        let (m, s) = mean_sd(&rs.iter().map(|r| r.rms_after * 1e3).collect::<Vec<_>>());
        let p = nums(&c[2]);
        check("comparison RMS after, mean", p[0], m, 3);
        check("comparison RMS after, sd", p[1], s, 3);
        let maxes: Vec<f64> = rs.iter().map(|r| r.max_after * 1e3).collect();
        let p = nums(&c[3]);
        check("comparison max after, mean", p[0], mean_sd(&maxes).0, 3);
        check("comparison max after, worst", p[1], maxes.iter().copied().fold(0.0, f64::max), 3);
        let (m, s) = mean_sd(&rs.iter().map(|r| r.wrench_rms).collect::<Vec<_>>());
        let p = nums(&c[4]);
        check("comparison wrench, mean", p[0], m, 2);
        check("comparison wrench, sd", p[1], s, 2);
        if ctrl == "pd" {
            continue;
        }
        // Eqs. (31) and (34) re-derived: zeta = 0.01, Kd_min = 100, eps_N = 0.5.
        let d_q = RigidModel::new(&sc.robot(), sc.friction).unwrap().viscous_min();
        let c = row(thm, &[name, ctrl]);
        let ult: Vec<f64> = rs.iter().map(|r| r.ultimate).collect();
        let p = nums(&c[2]);
        check("ultimate mean", p[0], mean_sd(&ult).0, 5);
        check("ultimate worst", p[1], ult.iter().copied().fold(0.0, f64::max), 5);
        let b31: Vec<f64> = rs.iter().map(|r| 0.01 * r.w_max * r.w_max / 4.0 / (d_q + 100.0)).collect();
        let b34: Vec<f64> =
            rs.iter().map(|r| (0.01 * r.w_max * r.w_max / 4.0 + 0.5 + r.d_max) / (d_q + 100.0)).collect();
        check("eq. 31", nums(&c[5])[0], b31.iter().copied().fold(f64::INFINITY, f64::min), 5);
        check("eq. 34", nums(&c[7])[0], b34.iter().copied().fold(f64::INFINITY, f64::min), 5);
        let holds = |b: &[f64]| rs.iter().zip(b).filter(|(r, b)| r.ultimate <= **b).count() as f64;
        assert_eq!(nums(&c[6])[0], holds(&b31), "eq. 31 holds count");
        assert_eq!(nums(&c[8])[0], holds(&b34), "eq. 34 holds count");
    }

    // Ablation: "no PD assist" built here from Config::improved() with the PD assist off.
    let abl = section(&page, "Ablation");
    for name in ["paper-fig4", "figure-eight"] {
        let sc = Scenario::builtin(name).unwrap();
        let robot = sc.robot();
        let mut c = Rbf::variant(&Context::of(&sc, &robot), |c| c.pd = None, true).unwrap();
        let opts = RunOptions { seed: Some(sc.seed), duration: Some(DURATION), sample_rate: 1.0 / sc.dt };
        let t0 = std::time::Instant::now();
        let run = omr_sim::run_with(&sc, &mut c, &opts).unwrap();
        // A whole simulated step here (rapier, traction, the controller, the log's samples).
        let whole_step_ns = t0.elapsed().as_nanos() as f64 / (DURATION / sc.dt);
        let r = recompute(&sc, &run);
        let cells = row(abl, &["no PD assist"]);
        let k = if name == "paper-fig4" { 1 } else { 3 };
        check("ablation first 10 s", nums(&cells[k])[0], r.first_rms * 1e3, 3);
        check("ablation steady", nums(&cells[k + 1])[0], r.rms_after * 1e3, 3);
        let cost = nums(&cells[6]);
        assert!(cost[1] >= cost[0], "step cost min <= median: {cost:?}");
        // The controller's step is a part of a whole simulated step, timed independently
        // just above: its minimum cannot exceed the whole step's mean (a cost in the wrong
        // unit, or per batch instead of per call, would). And it cannot be below 20 ns: a
        // K = 25 step is ~3k instructions, more than 6 per cycle at 5 GHz would take.
        assert!(
            cost[0] >= 20.0 && cost[0] < whole_step_ns,
            "{name}: step cost min {} ns outside [20 ns, whole simulated step {whole_step_ns:.0} ns)",
            cost[0]
        );
    }
    // "no Coulomb model term": rbf built here with `controller.coulomb_model = false`.
    let mut sc = Scenario::builtin("figure-eight").unwrap();
    sc.controller.coulomb_model = Some(false);
    let r = recompute(&sc, &full(&sc, "rbf", sc.seed));
    check("ablation without the Coulomb term", nums(&row(abl, &["no Coulomb model term"])[4])[0], r.rms_after * 1e3, 3);

    // rbf against ct: one row recomputed from runs made here, and the count of rows at or
    // below ct is the sentence's.
    let vs = section(&page, "Learning against the model");
    let sc = Scenario::builtin("paper-fig5").unwrap();
    let of = |c: &str| (0..2).map(|i| recompute(&sc, &full(&sc, c, sc.seed + i)).rms_after).collect::<Vec<_>>();
    let (a, b) = (of("rbf"), of("ct"));
    let c = row(vs, &["paper-fig5"]);
    check("versus rbf", nums(&c[1])[0], mean_sd(&a).0 * 1e3, 3);
    check("versus ct", nums(&c[2])[0], mean_sd(&b).0 * 1e3, 3);
    check("versus ratio", nums(&c[3])[0], mean_sd(&a).0 / mean_sd(&b).0, 2);
    assert_eq!(nums(&c[4])[0], a.iter().zip(&b).filter(|(x, y)| x <= y).count() as f64, "rbf ahead");
    let yes = vs.lines().filter(|l| l.starts_with("| ") && l.trim_end().ends_with("| yes |")).count();
    assert!(vs.contains(&format!("at or below `ct` on {yes} of 8 scenarios")), "the count sentence: {yes}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_options_exit_2_and_write_nothing() {
    let out = tmp("bad");
    for (args, needle) in [
        (vec!["--seeds", "0"], "seeds"),
        (vec!["--duration", "-1"], "duration"),
        (vec!["--sections", "/nonexistent/omr-sections"], "/nonexistent/omr-sections/scaling.md"),
    ] {
        let o = bin().arg("report").args(&args).arg("--out").arg(&out).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}: nothing written");
    }
}
