//! Robustness campaigns: runs on a plant that differs from the model the controller was
//! built for (Monte Carlo over mass, inertia and friction), and the two measurements the
//! fault campaign and the drift soak make on a run (recovery after a fault, the trend of a
//! signal). `docs/results.md` reports them; the tests in `tests/fault_*.rs`,
//! `tests/it/monte_carlo.rs` and `tests/it/drift_soak.rs` and the examples `monte_carlo`,
//! `fault_campaign` and `drift_soak` use them.

use rand_core::Rng;

use omr_sim::controllers::{self, Context};
use omr_sim::random::{stream_rng, uniform};
use omr_sim::robot::Robot;
use omr_sim::runner::{Run, RunOptions, Series, run_with};
use omr_sim::scenario::{RobotSpec, Scenario, ScenarioError};

/// Factors on the plant's parameters, and the seed of the run's disturbance and noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation {
    /// Factor on the chassis mass (and a payload's). Unitless, default 1.
    pub mass: f64,
    /// Factor on the chassis yaw inertia (and a payload's). Unitless, default 1.
    pub inertia: f64,
    /// Factor on every friction coefficient of the floor: traction `mu`, Coulomb and
    /// viscous rolling resistance, roller friction. Unitless, default 1.
    pub friction: f64,
    /// Seed of the run (disturbance realization, sensor noise). Default 0.
    pub seed: u64,
}

impl Default for Perturbation {
    fn default() -> Self {
        Self { mass: 1.0, inertia: 1.0, friction: 1.0, seed: 0 }
    }
}

impl Perturbation {
    /// Sample `index` of a campaign: each factor uniform in `[1 - spread, 1 + spread]`,
    /// independent, and a run seed, all from `index` alone (so sample 417 is the same
    /// whichever runs come before it, in any order, on any thread).
    pub fn sample(index: u64, spread: f64) -> Result<Self, ScenarioError> {
        if !(spread.is_finite() && (0.0..1.0).contains(&spread)) {
            return Err(ScenarioError::invalid("spread", "must be in [0, 1)"));
        }
        let mut rng = stream_rng(index, 0x3C_0000);
        let mut f = || 1.0 + spread * (2.0 * uniform(&mut rng) - 1.0);
        let (mass, inertia, friction) = (f(), f(), f());
        Ok(Self { mass, inertia, friction, seed: rng.next_u64() })
    }

    /// `robot` with the factors applied.
    pub fn apply(&self, robot: &Robot) -> Robot {
        let mut r = robot.clone();
        r.mass *= self.mass;
        r.inertia *= self.inertia;
        if let Some(p) = &mut r.payload {
            p.mass *= self.mass;
            p.inertia *= self.inertia;
        }
        let g = &mut r.ground;
        g.mu *= self.friction;
        g.rolling_coulomb *= self.friction;
        g.rolling_viscous *= self.friction;
        g.roller_viscous *= self.friction;
        r
    }
}

/// Runs `scenario` with controller `controller` built for the scenario's *nominal* robot
/// (its prior fitted on, `ct` modelling, the nominal parameters) on a plant perturbed by
/// `p`, with `p.seed` as the run's seed (it overrides `opts.seed`). The factors must be
/// positive (the plant's own checks refuse the rest, naming the field).
pub fn run_perturbed(
    scenario: &Scenario,
    controller: &str,
    p: &Perturbation,
    opts: &RunOptions,
) -> Result<Run, ScenarioError> {
    scenario.validate()?;
    let nominal = scenario.robot();
    let mut c = controllers::build(controller, &Context::of(scenario, &nominal))?;
    let mut perturbed = scenario.clone();
    perturbed.robot = RobotSpec::Inline(Box::new(p.apply(&nominal)));
    perturbed.payload = None;
    run_with(&perturbed, c.as_mut(), &RunOptions { seed: Some(p.seed), ..opts.clone() })
}

/// How a run came back from a fault, from its recorded series (true state).
///
/// The error is the position error `||(x_d - x, y_d - y)||`, smoothed as its RMS over a
/// trailing window (the "level"); the window keeps one unlucky disturbance sample from
/// deciding, and delays the verdict by at most its length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recovery {
    /// Pre-fault level: the largest level in `[fault - before, fault]`, m.
    pub before: f64,
    /// Largest level after the fault, m.
    pub peak: f64,
    /// Time of the peak after the fault, s.
    pub peak_at: f64,
    /// Time from the fault until the level is at or below `before` for good (to the end of
    /// the series), s; 0 if it never rose above it, `None` if it is above at the end.
    pub time: Option<f64>,
}

/// Measures [`Recovery`] in `series` after a fault at `fault_at` s, with a trailing RMS
/// window of `window` s and a pre-fault span of `before` s. `None` if the series does not
/// cover `[fault_at - before, fault_at]` or is not sampled finely enough for the window.
pub fn recovery(series: &Series, fault_at: f64, window: f64, before: f64) -> Option<Recovery> {
    let n = series.t.len();
    if n < 2 || !(window > 0.0 && before >= 0.0) || series.t[0] > fault_at - before - window {
        return None;
    }
    // Prefix sums of the squared error, so that every window costs O(1).
    let mut sum = Vec::with_capacity(n + 1);
    sum.push(0.0);
    for (q, q_d) in series.q.iter().zip(&series.q_d) {
        let (ex, ey) = (q_d[0] - q[0], q_d[1] - q[1]);
        sum.push(sum.last().copied().unwrap_or(0.0) + ex * ex + ey * ey);
    }
    let mut from = 0;
    let mut level = vec![f64::NAN; n];
    for i in 0..n {
        while series.t[from] <= series.t[i] - window {
            from += 1;
        }
        let count = i + 1 - from;
        if series.t[i] - window >= series.t[0] - 1e-9 {
            level[i] = ((sum[i + 1] - sum[from]) / count as f64).sqrt();
        }
    }
    let eps = 1e-9;
    let mut before_level = f64::NAN;
    let mut peak = (0.0, fault_at);
    let mut last_above = None;
    for i in 0..n {
        let t = series.t[i];
        if level[i].is_nan() {
            continue;
        }
        if t >= fault_at - before - eps && t <= fault_at + eps {
            before_level = if before_level.is_nan() { level[i] } else { before_level.max(level[i]) };
        }
    }
    if before_level.is_nan() {
        return None;
    }
    for i in 0..n {
        let t = series.t[i];
        if t > fault_at + eps && !level[i].is_nan() {
            if level[i] > peak.0 {
                peak = (level[i], t);
            }
            // A relative 1e-9: the prefix sums' round-off must not count as a rise.
            if level[i] > before_level * (1.0 + 1e-9) {
                last_above = Some(i);
            }
        }
    }
    let time = match last_above {
        None => Some(0.0),
        Some(i) if i + 1 < n => Some(series.t[i + 1] - fault_at),
        Some(_) => None,
    };
    Some(Recovery { before: before_level, peak: peak.0, peak_at: peak.1, time })
}

/// Least-squares slope of `y` against `t` (units of `y` per unit of `t`); `None` for
/// fewer than two points, unequal lengths, a non-finite value or all `t` equal.
pub fn trend(t: &[f64], y: &[f64]) -> Option<f64> {
    if t.len() != y.len() || t.len() < 2 || !t.iter().chain(y).all(|x| x.is_finite()) {
        return None;
    }
    let n = t.len() as f64;
    let (mt, my) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sty, mut stt) = (0.0, 0.0);
    for (a, b) in t.iter().zip(y) {
        sty += (a - mt) * (b - my);
        stt += (a - mt) * (a - mt);
    }
    if stt > 0.0 { Some(sty / stt) } else { None }
}

/// Start of the Monte Carlo's "after the transient" window, s: the learning transient of
/// `rbf` on `paper-fig4` (pretrained.rs: 50 mm in the first 5 s, 2 mm in [10, 20] s).
pub const MONTE_CARLO_TRANSIENT: f64 = 10.0;

/// The Monte Carlo's bound on every run's max position error after the transient, m:
/// 1.5 x the largest of the 1000-run campaign (3.6 mm), far inside what the feedback alone
/// guarantees (`docs/results.md`, "Monte Carlo").
pub const MONTE_CARLO_BOUND: f64 = 0.0055;

/// The drift soak's disturbance bound per axis `[N, N, N m]` (paper-fig4's).
pub const SOAK_BOUND: [f64; 3] = [3.0, 3.0, 2.0];

/// The drift soak's scenario: the `rbf-paper` law's setting (the paper's gains, its
/// e-modification `zeta` as given, no weight bound) holding a fixed set-point for
/// `duration` s under `paper-fig4`'s random bounded disturbance, starting on the set-point
/// at rest. Nothing excites the network: the setting where an adaptive law without
/// leakage drifts.
pub fn soak_scenario(zeta: f64, duration: f64) -> Result<Scenario, ScenarioError> {
    use omr_sim::disturbance::{Disturbance, DisturbanceKind, Envelope, Frame};
    use omr_sim::reference::Reference;
    let mut sc = Scenario::builtin("paper-fig4")?;
    sc.name = "drift-soak".into();
    sc.description = "a fixed set-point under a random bounded disturbance".into();
    sc.duration = duration;
    sc.transient = None;
    sc.reference = Reference::Hold { pose: [0.0, 0.0, 0.0] };
    sc.initial = Default::default();
    sc.controller.zeta = Some(zeta);
    sc.controller.w_max = None;
    sc.disturbances = vec![Disturbance {
        kind: DisturbanceKind::RandomBounded { bound: SOAK_BOUND, hold: 0.05, filter: 0.0 },
        start: 0.0,
        end: f64::INFINITY,
        envelope: Envelope::Constant,
        frame: Frame::Body,
    }];
    sc.validate()?;
    Ok(sc)
}

/// What a drift soak measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Soak {
    /// Least-squares slope of `||W||_F` over the second half, 1/s (units of W per s).
    pub slope: f64,
    /// Mean `||W||_F` over the second half.
    pub mean: f64,
    /// `||W||_F` at half time and at the end.
    pub half: f64,
    /// `||W||_F` at the end.
    pub end: f64,
    /// RMS position error over the second half, m.
    pub position_rms: f64,
    /// Physics steps run.
    pub steps: u64,
}

impl Soak {
    /// The second half's trend as a fraction of the mean: `slope (T / 2) / mean`, the
    /// relative rise of `||W||` the trend line gives over the half.
    pub fn relative_rise(&self, duration: f64) -> f64 {
        self.slope * 0.5 * duration / self.mean
    }
}

/// Runs the drift soak ([`soak_scenario`]) with `rbf-paper`, `||W||_F` sampled at 10 Hz.
pub fn drift_soak(zeta: f64, duration: f64) -> Result<Soak, ScenarioError> {
    let sc = soak_scenario(zeta, duration)?;
    let r = omr_sim::runner::run(&sc, "rbf-paper", &RunOptions { sample_rate: 10.0, ..RunOptions::default() })?;
    let s = &r.series;
    let from = s.t.iter().position(|t| *t >= 0.5 * duration).unwrap_or(0);
    let (t, w) = (&s.t[from..], &s.w_norm[from..]);
    let slope = trend(t, w).ok_or_else(|| ScenarioError::invalid("duration", "too short for a trend"))?;
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    let mut e2 = 0.0;
    for (q, q_d) in s.q[from..].iter().zip(&s.q_d[from..]) {
        e2 += (q_d[0] - q[0]).powi(2) + (q_d[1] - q[1]).powi(2);
    }
    Ok(Soak {
        slope,
        mean,
        half: w[0],
        end: w[w.len() - 1],
        position_rms: (e2 / w.len() as f64).sqrt(),
        steps: r.metrics.steps,
    })
}

/// The fault campaign's cases, in order (see [`fault_case`]).
pub const FAULTS: [&str; 10] = [
    "sensor-nan",
    "stale-measurements",
    "dt-jitter",
    "missed-deadlines",
    "dt-zero",
    "wheel-failure",
    "wheel-failure-unreported",
    "motor-saturation",
    "payload-step",
    "friction-drop",
];

/// How long after a motor fails its driver reports it in the `wheel-failure` case, s: a
/// driver sees a dead motor within a few current-control periods; 20 ms is a slow one.
pub const WHEEL_REPORT_DELAY: f64 = 0.02;

/// The scenario every case starts from.
pub const BASE: &str = "circle";

/// When every case's fault starts, s: well after the learning transient of `rbf` on
/// `paper-fig4` (10 s), with 10 s of steady tracking before it to measure the pre-fault
/// level on.
pub const FAULT_AT: f64 = 20.0;

/// One case of the fault campaign: `paper-fig4` (its gains and random bounded
/// disturbance), shortened to [`FaultCase::scenario`]'s duration, with one fault.
#[derive(Clone, Debug, PartialEq)]
pub struct FaultCase {
    /// Name (one of [`FAULTS`]).
    pub name: &'static str,
    /// What happens.
    pub description: &'static str,
    /// The scenario with the fault in it.
    pub scenario: Scenario,
    /// Start of the fault, s.
    pub fault_at: f64,
    /// End of the fault, s (`None`: it lasts to the end of the run).
    pub fault_end: Option<f64>,
}

/// The fault campaign's case `name` (see [`FAULTS`]), starting at [`FAULT_AT`], the run
/// lasting 30 s beyond it.
pub fn fault_case(name: &str) -> Result<FaultCase, ScenarioError> {
    use omr_sim::disturbance::{Action, Event, WheelFault};
    use omr_sim::robot::{Ground, Mount, Payload};
    use omr_sim::timing::{TimingFault, TimingFaultKind};
    let mut sc = Scenario::builtin(BASE)?;
    let t0 = FAULT_AT;
    sc.duration = t0 + 30.0;
    // `circle-sensor-nan`: a scenario name is a plain file-name component (no `/`).
    sc.name = format!("{BASE}-{name}");
    let event = |at: f64, action: Action| Event { at, action };
    // Every 10 ms for 2 s.
    let burst = |kind: TimingFaultKind| -> Vec<TimingFault> {
        (0..200).map(|i| TimingFault { at: t0 + 0.01 * i as f64, kind }).collect()
    };
    let (name, description, fault_end): (&'static str, &'static str, Option<f64>) = match name {
        "sensor-nan" => {
            sc.events.push(event(t0, Action::SensorNan { frames: 100 }));
            ("sensor-nan", "100 NaN sensor frames (100 ms): every control step refused, zero wrench", Some(t0 + 0.1))
        }
        "stale-measurements" => {
            sc.events.push(event(t0, Action::SensorDropout { frames: 300 }));
            ("stale-measurements", "300 dropped frames (300 ms): the last measurement is repeated", Some(t0 + 0.3))
        }
        "dt-jitter" => {
            // 0.2 ms physics so that the period can jitter by less than a whole millisecond.
            sc.dt = 2e-4;
            sc.control_rate = Some(1000.0);
            sc.timing.faults.push(TimingFault { at: t0, kind: TimingFaultKind::Jitter { amount: 0.9, duration: 5.0 } });
            (
                "dt-jitter",
                "5 s of +-90 % jitter of the 1 ms control period (0.2 to 1.8 ms, on a 0.2 ms physics step)",
                Some(t0 + 5.0),
            )
        }
        "missed-deadlines" => {
            sc.timing.faults = burst(TimingFaultKind::Missed { periods: 9 });
            (
                "missed-deadlines",
                "2 s of missing 9 deadlines in 10: the wrench held 10 ms, dt = 10 x nominal",
                Some(t0 + 2.0),
            )
        }
        "dt-zero" => {
            sc.timing.faults = burst(TimingFaultKind::Repeat { calls: 1 });
            (
                "dt-zero",
                "2 s of a second call with dt = 0 after every tenth step (refused: zero wrench for 1 ms)",
                Some(t0 + 2.0),
            )
        }
        "wheel-failure" => {
            let detected_after = Some(WHEEL_REPORT_DELAY);
            sc.events.push(event(t0, Action::WheelFault { wheel: 1, fault: WheelFault::ZeroTorque, detected_after }));
            (
                "wheel-failure",
                "wheel 1 (front right) loses its motor for good; its driver reports it 20 ms later and the \
                 allocation moves its share to the other three wheels",
                Some(t0 + WHEEL_REPORT_DELAY),
            )
        }
        "wheel-failure-unreported" => {
            sc.events
                .push(event(t0, Action::WheelFault { wheel: 1, fault: WheelFault::ZeroTorque, detected_after: None }));
            (
                "wheel-failure-unreported",
                "wheel 1 (front right) loses its motor for good and nobody is told: the allocation keeps \
                 commanding it",
                None,
            )
        }
        "motor-saturation" => {
            sc.events.push(event(t0, Action::MotorDerate { scale: 0.05 }));
            sc.events.push(event(t0 + 5.0, Action::MotorDerate { scale: 1.0 }));
            (
                "motor-saturation",
                "5 s of the motors derated to 5 % of their torque (0.35 N m): they saturate",
                Some(t0 + 5.0),
            )
        }
        "payload-step" => {
            let robot = sc.robot();
            let payload = Payload {
                mass: 0.5 * robot.mass,
                inertia: 0.5 * robot.inertia,
                offset: [0.0, 0.0],
                mount: Mount::Fixed,
            };
            sc.events.push(event(t0, Action::AddPayload { payload }));
            ("payload-step", "+50 % mass and inertia (a 45 kg load) put on at the center, for good", None)
        }
        "friction-drop" => {
            let g = sc.robot().ground;
            let s = 0.2;
            let ground = Ground {
                mu: s * g.mu,
                rolling_coulomb: s * g.rolling_coulomb,
                rolling_viscous: s * g.rolling_viscous,
                roller_viscous: s * g.roller_viscous,
                v_smooth: g.v_smooth,
            };
            sc.events.push(event(t0, Action::Ground { ground }));
            (
                "friction-drop",
                "onto a slippery floor for good: traction, rolling resistance and roller friction all drop to 20 %",
                None,
            )
        }
        other => return Err(ScenarioError::invalid("fault", format!("no fault case `{other}`"))),
    };
    sc.description = description.to_string();
    sc.validate()?;
    Ok(FaultCase { name, description, scenario: sc, fault_at: t0, fault_end })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A series whose position error is `e(t)` along x, at 100 Hz.
    fn series(e: impl Fn(f64) -> f64, end: f64) -> Series {
        let mut s = Series::default();
        let n = (end * 100.0).round() as usize;
        for i in 0..=n {
            let t = i as f64 * 0.01;
            s.t.push(t);
            s.q.push([0.0, 0.0, 0.0]);
            s.q_d.push([e(t), 0.0, 0.0]);
        }
        s
    }

    #[test]
    fn recovery_of_a_decaying_step_matches_the_closed_form() {
        // 1 mm up to the fault at 10 s; then 1 mm + 20 mm exp(-(t - 10) / 2). Windows of
        // half a sample: the level is the error itself.
        let e = |before: f64| move |t: f64| if t < 10.005 { before } else { 1e-3 + 20e-3 * (-(t - 10.0) / 2.0).exp() };
        let s = series(e(1e-3), 40.0);
        let r = recovery(&s, 10.0, 0.005, 5.0).unwrap();
        assert!((r.before - 1e-3).abs() < 1e-12);
        let peak = 1e-3 + 20e-3 * (-0.005f64).exp();
        assert!((r.peak - peak).abs() < 1e-12 && (r.peak_at - 10.01).abs() < 1e-9, "{r:?}");
        // The error stays above 1 mm for ever (it only tends to it): no recovery.
        assert_eq!(r.time, None);
        // Against a pre-fault level of 2 mm: e = 2 mm at t = 10 + 2 ln 20.
        let r2 = recovery(&series(e(2e-3), 40.0), 10.0, 0.005, 5.0).unwrap();
        let want = 2.0 * 20f64.ln();
        assert!((r2.time.unwrap() - want).abs() < 0.02, "{r2:?} vs {want}");
    }

    #[test]
    fn no_rise_is_zero_and_short_series_is_none() {
        let s = series(|_| 1e-3, 20.0);
        let r = recovery(&s, 10.0, 1.0, 5.0).unwrap();
        assert_eq!(r.time, Some(0.0), "{r:?}");
        assert!((r.before - 1e-3).abs() < 1e-15);
        assert!(recovery(&s, 3.0, 1.0, 5.0).is_none(), "the pre-fault span starts before the series");
        assert!(recovery(&Series::default(), 3.0, 1.0, 1.0).is_none());
    }

    #[test]
    fn trend_is_the_least_squares_slope() {
        let t: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let y: Vec<f64> = t.iter().map(|x| 3.0 - 0.25 * x + if *x as i64 % 2 == 0 { 1.0 } else { -1.0 }).collect();
        // The alternating +-1 has slope 1 / (sum (t - mean)^2) * sum (t - mean) (+-1) =
        // (-50) / 83325 over 100 points: exactly -0.25 - 50 / 83325.
        let want = -0.25 - 50.0 / 83325.0;
        assert!((trend(&t, &y).unwrap() - want).abs() < 1e-12);
        assert_eq!(trend(&[1.0, 1.0], &[0.0, 1.0]), None);
        assert_eq!(trend(&[1.0], &[0.0]), None);
        assert_eq!(trend(&[1.0, 2.0], &[0.0, f64::NAN]), None);
    }

    #[test]
    fn samples_are_within_the_spread_and_independent_of_order() {
        let a: Vec<Perturbation> = (0..200).map(|i| Perturbation::sample(i, 0.3).unwrap()).collect();
        for p in &a {
            for f in [p.mass, p.inertia, p.friction] {
                assert!((0.7..=1.3).contains(&f), "{p:?}");
            }
        }
        assert_eq!(Perturbation::sample(117, 0.3).unwrap(), a[117]);
        let lo = a.iter().filter(|p| p.mass < 0.8).count();
        let hi = a.iter().filter(|p| p.mass > 1.2).count();
        // Uniform: a sixth of the samples in each outer band (33 of 200), well within 15..55.
        assert!((15..55).contains(&lo) && (15..55).contains(&hi), "{lo} {hi}");
        assert!(Perturbation::sample(0, 1.0).is_err() && Perturbation::sample(0, f64::NAN).is_err());
    }
}
