//! Faults of the control loop's timing: jitter of the control period, missed deadlines and
//! a controller called twice at one instant (`dt = 0`).
//!
//! The plant runs on its fixed physics step; the controller runs at instants on that grid.
//! Without faults they are every [`Scenario::control_ratio`](crate::Scenario::control_ratio)
//! steps and the controller is handed that period. With [`Timing::jitter`] each period is
//! drawn around the nominal one and rounded to whole physics steps; after
//! [`TimingFaultKind::Missed`] the last wrench is held over the missed periods. In every case
//! the controller is handed the time that really passed since its previous step, as a real
//! controller reading a clock would be, so a missed deadline of 9 periods is a step with
//! `dt` = 10 x nominal. [`TimingFaultKind::Repeat`] calls the controller once more at the
//! same instant with `dt = 0` (a timer that fires twice); the runner applies what that call
//! returns (omr-core refuses `dt <= 0`: a zero wrench for one period, counted in
//! [`Metrics::rejected_steps`](crate::Metrics::rejected_steps)).
//!
//! ```toml
//! [timing]
//! jitter = 0.5                                            # +-50 % of the control period
//! faults = [{ at = 20.0, kind = { type = "missed", periods = 9 } },
//!           { at = 25.0, kind = { type = "repeat", calls = 3 } },
//!           { at = 30.0, kind = { type = "jitter", amount = 0.9, duration = 5.0 } }]
//! ```

use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::error::{SimError, non_negative};
use crate::random::{stream_rng, uniform};

/// Most periods one [`TimingFaultKind::Missed`] may skip (a 10 s stall at 1 kHz).
pub const MAX_MISSED: u32 = 10_000;

/// Timing of the control loop. The default is the nominal schedule, no faults.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Timing {
    /// Relative jitter of the control period: each period is `T (1 + jitter u)`, `u`
    /// uniform in `[-1, 1]` (seeded by the run's seed), rounded to whole physics steps and
    /// at least one. Unitless, in `[0, 1]`; default 0 (no jitter). With one physics step
    /// per control period the rounding leaves periods of 1 or 2 steps only: use a finer
    /// physics step to resolve smaller jitter.
    pub jitter: f64,
    /// Missed deadlines and repeated calls, at given times.
    pub faults: Vec<TimingFault>,
}

/// A timing fault at a given time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingFault {
    /// When, s: it affects the first control step due at or after it.
    pub at: f64,
    /// What.
    pub kind: TimingFaultKind,
}

/// What goes wrong with the schedule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TimingFaultKind {
    /// The next `periods` control steps do not run (the wrench is held); the one after is
    /// handed `dt = (periods + 1) T`.
    Missed {
        /// Control steps skipped, 1 to [`MAX_MISSED`].
        periods: u32,
    },
    /// After the next control step, the controller is called `calls` more times at the
    /// same instant, on the same measurement, with `dt = 0`.
    Repeat {
        /// Extra calls, 1 to 1000.
        calls: u32,
    },
    /// For `duration` s the period jitters by `amount` (as [`Timing::jitter`], which it
    /// replaces meanwhile).
    Jitter {
        /// Relative jitter, in `[0, 1]`.
        amount: f64,
        /// How long, s (> 0).
        duration: f64,
    },
}

impl Timing {
    /// Checks every field; the error names it (`timing.jitter`, `timing.faults[2].at`, ...).
    pub fn validate(&self) -> Result<(), SimError> {
        non_negative("timing.jitter", self.jitter)?;
        if self.jitter > 1.0 {
            return Err(SimError::param("timing.jitter", "at most 1"));
        }
        for (i, f) in self.faults.iter().enumerate() {
            non_negative(&format!("timing.faults[{i}].at"), f.at)?;
            match f.kind {
                TimingFaultKind::Missed { periods } if !(1..=MAX_MISSED).contains(&periods) => {
                    return Err(SimError::param(format!("timing.faults[{i}].kind.periods"), "1 to 10000"));
                }
                TimingFaultKind::Repeat { calls } if !(1..=1000).contains(&calls) => {
                    return Err(SimError::param(format!("timing.faults[{i}].kind.calls"), "1 to 1000"));
                }
                TimingFaultKind::Jitter { amount, duration } => {
                    non_negative(&format!("timing.faults[{i}].kind.amount"), amount)?;
                    if amount > 1.0 {
                        return Err(SimError::param(format!("timing.faults[{i}].kind.amount"), "at most 1"));
                    }
                    crate::error::positive(&format!("timing.faults[{i}].kind.duration"), duration)?;
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// One control call the schedule asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Call {
    /// The `dt` to hand the controller, s.
    pub dt: f64,
    /// Extra calls with `dt = 0` right after it.
    pub repeats: u32,
}

/// The schedule's running state.
#[derive(Clone, Debug)]
pub(crate) struct Schedule {
    jitter: f64,
    faults: Vec<TimingFault>,
    next_fault: usize,
    rng: Xoshiro256PlusPlus,
    ratio: u64,
    dt: f64,
    /// Physics step of the next control step, and of the last one that ran.
    next: u64,
    last: Option<u64>,
    missed: u32,
    repeats: u32,
    /// A [`TimingFaultKind::Jitter`] burst: its amount, and when it ends, s.
    burst: Option<(f64, f64)>,
}

impl Schedule {
    pub fn new(timing: &Timing, seed: u64, ratio: u64, dt: f64) -> Self {
        let mut faults = timing.faults.clone();
        faults.sort_by(|a, b| a.at.total_cmp(&b.at));
        Self {
            jitter: timing.jitter,
            faults,
            next_fault: 0,
            rng: stream_rng(seed, 0x7141_0000),
            ratio,
            dt,
            next: 0,
            last: None,
            missed: 0,
            repeats: 0,
            burst: None,
        }
    }

    /// Whole physics steps until the next control step, from time `t`.
    fn period(&mut self, t: f64) -> u64 {
        let jitter = match self.burst {
            Some((amount, end)) if t < end => amount,
            _ => self.jitter,
        };
        if jitter == 0.0 {
            return self.ratio;
        }
        let u = 2.0 * uniform(&mut self.rng) - 1.0;
        ((self.ratio as f64 * (1.0 + jitter * u)).round() as u64).max(1)
    }

    /// At physics step `k`: the control call due now, if any.
    pub fn due(&mut self, k: u64) -> Option<Call> {
        if k < self.next {
            return None;
        }
        let t = k as f64 * self.dt;
        // Half a step of tolerance, as for the plant's events.
        while self.next_fault < self.faults.len() && self.faults[self.next_fault].at <= t + 0.5 * self.dt {
            match self.faults[self.next_fault].kind {
                TimingFaultKind::Missed { periods } => self.missed = self.missed.max(periods),
                TimingFaultKind::Repeat { calls } => self.repeats += calls,
                TimingFaultKind::Jitter { amount, duration } => {
                    self.burst = Some((amount, self.faults[self.next_fault].at + duration));
                }
            }
            self.next_fault += 1;
        }
        self.next = k + self.period(t);
        if self.missed > 0 {
            self.missed -= 1;
            return None;
        }
        // The time since the previous step; the first step is handed the nominal period.
        let dt = match self.last {
            Some(last) => (k - last) as f64 * self.dt,
            None => self.ratio as f64 * self.dt,
        };
        self.last = Some(k);
        let repeats = core::mem::take(&mut self.repeats);
        Some(Call { dt, repeats })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn calls(t: &Timing, ratio: u64, steps: u64) -> Vec<(u64, Call)> {
        let mut s = Schedule::new(t, 3, ratio, 1e-3);
        (0..steps).filter_map(|k| s.due(k).map(|c| (k, c))).collect()
    }

    #[test]
    fn nominal_schedule_is_every_ratio_steps_with_the_nominal_period() {
        let c = calls(&Timing::default(), 4, 40);
        assert_eq!(c.len(), 10);
        for (i, (k, call)) in c.iter().enumerate() {
            assert_eq!(*k, 4 * i as u64);
            assert_eq!(call.dt, 4.0 * 1e-3);
            assert_eq!(call.repeats, 0);
        }
    }

    #[test]
    fn missed_deadlines_hold_and_hand_over_the_elapsed_time() {
        let t = Timing {
            faults: vec![TimingFault { at: 0.010, kind: TimingFaultKind::Missed { periods: 9 } }],
            ..Timing::default()
        };
        let c = calls(&t, 1, 40);
        // Steps 10..=18 do not run; step 19 is handed 10 periods (19 - 9).
        let ks: Vec<u64> = c.iter().map(|(k, _)| *k).collect();
        assert!(ks.contains(&9) && !ks.iter().any(|k| (10..19).contains(k)) && ks.contains(&19));
        let at19 = c.iter().find(|(k, _)| *k == 19).unwrap().1;
        assert!((at19.dt - 10e-3).abs() < 1e-15);
        let at20 = c.iter().find(|(k, _)| *k == 20).unwrap().1;
        assert!((at20.dt - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn repeats_come_with_one_step() {
        let t = Timing {
            faults: vec![TimingFault { at: 0.005, kind: TimingFaultKind::Repeat { calls: 3 } }],
            ..Timing::default()
        };
        let c = calls(&t, 1, 10);
        let r: Vec<u32> = c.iter().map(|(_, c)| c.repeats).collect();
        assert_eq!(r, [0, 0, 0, 0, 0, 3, 0, 0, 0, 0]);
    }

    #[test]
    fn jitter_stays_in_its_band_and_dt_is_the_elapsed_time() {
        let t = Timing { jitter: 0.5, ..Timing::default() };
        let c = calls(&t, 10, 100_000);
        let mut lengths = std::collections::BTreeSet::new();
        for w in c.windows(2) {
            let gap = w[1].0 - w[0].0;
            assert!((5..=15).contains(&gap), "{gap}");
            assert!((w[1].1.dt - gap as f64 * 1e-3).abs() < 1e-15);
            lengths.insert(gap);
        }
        // Every period from 5 to 15 steps occurs (uniform u, 11 values).
        assert_eq!(lengths.len(), 11, "{lengths:?}");
        // The mean period is the nominal one (u has mean 0): 100 s / ~10 ms.
        let mean = (c.last().unwrap().0 - c[0].0) as f64 / (c.len() - 1) as f64;
        assert!((mean - 10.0).abs() < 0.1, "{mean}");
    }

    #[test]
    fn a_jitter_burst_ends_on_time() {
        let t = Timing {
            faults: vec![TimingFault { at: 1.0, kind: TimingFaultKind::Jitter { amount: 0.8, duration: 2.0 } }],
            ..Timing::default()
        };
        let c = calls(&t, 10, 5000);
        for w in c.windows(2) {
            let (k, gap) = (w[0].0, w[1].0 - w[0].0);
            if !(1000..3000).contains(&k) {
                assert_eq!(gap, 10, "at step {k}");
            } else {
                assert!((2..=18).contains(&gap));
            }
        }
        assert!(c.windows(2).any(|w| w[1].0 - w[0].0 != 10), "it does jitter");
    }

    #[test]
    fn bad_timing_is_refused_naming_the_field() {
        let bad = [
            (Timing { jitter: -0.1, ..Timing::default() }, "timing.jitter"),
            (Timing { jitter: 1.5, ..Timing::default() }, "timing.jitter"),
            (Timing { jitter: f64::NAN, ..Timing::default() }, "timing.jitter"),
            (
                Timing {
                    faults: vec![TimingFault { at: f64::NAN, kind: TimingFaultKind::Repeat { calls: 1 } }],
                    ..Timing::default()
                },
                "timing.faults[0].at",
            ),
            (
                Timing {
                    faults: vec![TimingFault { at: 1.0, kind: TimingFaultKind::Missed { periods: 0 } }],
                    ..Timing::default()
                },
                "timing.faults[0].kind.periods",
            ),
            (
                Timing {
                    faults: vec![TimingFault { at: 1.0, kind: TimingFaultKind::Repeat { calls: 1001 } }],
                    ..Timing::default()
                },
                "timing.faults[0].kind.calls",
            ),
            (
                Timing {
                    faults: vec![TimingFault { at: 1.0, kind: TimingFaultKind::Jitter { amount: 1.1, duration: 1.0 } }],
                    ..Timing::default()
                },
                "timing.faults[0].kind.amount",
            ),
            (
                Timing {
                    faults: vec![TimingFault { at: 1.0, kind: TimingFaultKind::Jitter { amount: 0.1, duration: 0.0 } }],
                    ..Timing::default()
                },
                "timing.faults[0].kind.duration",
            ),
        ];
        for (t, field) in bad {
            match t.validate() {
                Err(SimError::InvalidParameter { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{t:?}: {other:?}"),
            }
        }
    }
}
