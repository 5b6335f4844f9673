//! The wheel monitor against a rigid-body plant integrated here: four mecanum wheels
//! rolling without slip, viscous losses, a random bounded disturbance held 50 ms, the same
//! torque commanded to every wheel (a pure forward push). A dead wheel is found within
//! 100 ms, one asked for less than the disturbance can hide only with the null-space probe;
//! bounded disturbance alone, a torque limit shared by every motor and a slipping wheel
//! raise nothing, probe or not; a refused config names its field. `f32` and `f64`.

use omr_core::nalgebra::{Matrix3, SVector, Vector3};
use omr_core::{MonitorConfig, MonitorError, Real, WheelLayout, WheelMonitor};

const MASS: f64 = 90.0;
const INERTIA: f64 = 7.0;
const J: f64 = 0.01;
const RADIUS: f64 = 0.0762;
/// Per wheel, rim force 8 N: twice what the disturbance can hide on one wheel.
const TORQUE: f64 = 8.0 * RADIUS;
const DT: f64 = 0.001;

/// What happens to the delivered torques from `at` on.
#[derive(Clone, Copy)]
enum Event {
    None,
    /// Wheel `k` delivers nothing.
    Dead(usize),
    /// Every motor limited to this torque (N m).
    Limit(f64),
    /// Wheel `k` delivers nothing and its encoder reads this much above the rolling speed
    /// (rad/s).
    SlipDead(usize, f64),
}

/// xorshift64*: a uniform in `[-1, 1)`.
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    let x = state.wrapping_mul(0x2545_f491_4f6c_dd1d);
    (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Runs the plant for `seconds` with `event` at `at`; returns the first failure verdict
/// (time, wheel).
fn run<T: Real>(seconds: f64, at: f64, event: Event, seed: u64) -> Option<(f64, usize)> {
    run_with::<T>(seconds, at, event, seed, TORQUE, false)
}

/// [`run`] with `torque` (N m) commanded to every wheel and, with `probe`, the monitor's
/// null-space probe added to it ([`WheelMonitor::probe`]): the plant gets what is sent, the
/// monitor is told it.
fn run_with<T: Real>(seconds: f64, at: f64, event: Event, seed: u64, torque: f64, probe: bool) -> Option<(f64, usize)> {
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, 7.0).unwrap();
    let lt = WheelLayout::<T, 4>::mecanum(T::of(0.25), T::of(0.22), T::of(RADIUS), T::of(7.0)).unwrap();
    let b = *layout.matrix();
    let viscous = Matrix3::from_diagonal(&Vector3::new(100.0, 100.0, 10.0));
    let mut cfg = MonitorConfig::<T>::new(T::of(MASS), T::of(INERTIA));
    cfg.wheel_inertia = T::of(J);
    cfg.viscous = viscous.map(T::of);
    // The plant below is the monitor's model exactly: no parameter tolerance.
    cfg.model_tolerance = T::zero();
    let mut mon = WheelMonitor::new(cfg, &lt).unwrap();
    // Generalized mass with the wheels' spin reflected, and its inverse.
    let m_eff =
        Matrix3::from_diagonal(&Vector3::new(MASS, MASS, INERTIA)) + b * b.transpose() * (J / (RADIUS * RADIUS));
    let m_inv = m_eff.try_inverse().unwrap();
    let mut v = Vector3::zeros();
    let mut d = Vector3::zeros();
    let mut rng = seed.max(1);
    let asked = SVector::<T, 4>::repeat(T::of(torque));
    let steps = (seconds / DT).round() as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        if k % 50 == 0 {
            d = Vector3::new(3.0 * uniform(&mut rng), 3.0 * uniform(&mut rng), 2.0 * uniform(&mut rng));
        }
        let sent = if probe { mon.probe(&lt, &asked) } else { asked };
        let cmd = sent.map(|x| x.to_f64());
        let mut delivered = cmd;
        let mut slip = SVector::<f64, 4>::zeros();
        if t >= at {
            match event {
                Event::None => {}
                Event::Dead(w) => delivered[w] = 0.0,
                Event::Limit(l) => delivered = delivered.map(|x| x.clamp(-l, l)),
                Event::SlipDead(w, s) => {
                    delivered[w] = 0.0;
                    slip[w] = s;
                }
            }
        }
        // Body frame: (M + B B^T J / r^2) dv = B t / r - C(v) v - D v + d.
        let coriolis = Vector3::new(-MASS * v[2] * v[1], MASS * v[2] * v[0], 0.0);
        let dv = m_inv * (b * delivered / RADIUS - coriolis - viscous * v + d);
        v += dv * DT;
        let w = b.transpose() * v / RADIUS + slip;
        let verdict = mon.update(&v.map(T::of), &w.map(T::of), &sent, T::of(DT));
        if let Some(k) = verdict.newly_failed {
            return Some((t + DT, k));
        }
    }
    None
}

fn dead_wheel_found_within_100_ms<T: Real>() {
    for seed in 1..=5u64 {
        for wheel in 0..4 {
            let got = run::<T>(12.0, 10.0, Event::Dead(wheel), seed);
            let (t, k) = got.unwrap_or_else(|| panic!("seed {seed} wheel {wheel}: not found"));
            assert_eq!(k, wheel, "seed {seed}");
            assert!(t > 10.0 && t - 10.0 <= 0.1, "seed {seed} wheel {wheel}: {:.3} s after", t - 10.0);
        }
    }
}

#[test]
fn dead_wheel_found_within_100_ms_f64() {
    dead_wheel_found_within_100_ms::<f64>();
}

#[test]
fn dead_wheel_found_within_100_ms_f32() {
    dead_wheel_found_within_100_ms::<f32>();
}

/// Rim force 2 N per wheel: well inside what the disturbance (3 N per axis) can hide.
const LITTLE: f64 = 2.0 * RADIUS;

/// Of the 20 dead-wheel cases (5 seeds, 4 wheels) with every wheel asked for
/// [`LITTLE`], how many are found within 100 ms, and the right wheel; with `probe`.
fn found_little<T: Real>(probe: bool) -> usize {
    let mut found = 0;
    for seed in 1..=5u64 {
        for wheel in 0..4 {
            if let Some((t, k)) = run_with::<T>(11.0, 10.0, Event::Dead(wheel), seed, LITTLE, probe) {
                assert_eq!(k, wheel, "seed {seed}: the wrong wheel, probe {probe}");
                found += usize::from(t > 10.0 && t - 10.0 <= 0.1);
            }
        }
    }
    found
}

fn a_wheel_asked_for_little_is_found_in_time_only_with_the_probe<T: Real>() {
    let without = found_little::<T>(false);
    assert!(without <= 5, "{without} of 20 found without the probe: the case is not hard");
    assert_eq!(found_little::<T>(true), 20, "with the probe");
}

#[test]
fn a_wheel_asked_for_little_is_found_in_time_only_with_the_probe_f64() {
    a_wheel_asked_for_little_is_found_in_time_only_with_the_probe::<f64>();
}

#[test]
fn a_wheel_asked_for_little_is_found_in_time_only_with_the_probe_f32() {
    a_wheel_asked_for_little_is_found_in_time_only_with_the_probe::<f32>();
}

#[test]
fn the_probe_raises_no_false_alarm() {
    for seed in 1..=20u64 {
        let none = run_with::<f64>(30.0, f64::INFINITY, Event::None, seed, LITTLE, true);
        assert_eq!(none, None, "disturbance alone, seed {seed}");
    }
    for seed in 1..=5u64 {
        // Every motor limited below what the probe asks of it.
        let limit = run_with::<f64>(12.0, 10.0, Event::Limit(0.5 * LITTLE), seed, LITTLE, true);
        assert_eq!(limit, None, "shared limit, seed {seed}");
    }
    assert_eq!(run_with::<f32>(12.0, 10.0, Event::SlipDead(1, 1.0), 3, LITTLE, true), None, "slip");
}

#[test]
fn a_dead_wheel_still_commanded_after_its_verdict_is_not_blamed_on_another() {
    // The caller keeps commanding wheel 1 after the verdict (it did not reallocate): its
    // missing force is the failed wheel's, and no second wheel is declared in 5 s.
    for seed in 1..=3u64 {
        let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, 7.0).unwrap();
        let b = *layout.matrix();
        let viscous = Matrix3::from_diagonal(&Vector3::new(100.0, 100.0, 10.0));
        let mut cfg = MonitorConfig::<f64>::new(MASS, INERTIA);
        cfg.wheel_inertia = J;
        cfg.viscous = viscous;
        cfg.model_tolerance = 0.0;
        let mut mon = WheelMonitor::new(cfg, &layout).unwrap();
        let m_eff =
            Matrix3::from_diagonal(&Vector3::new(MASS, MASS, INERTIA)) + b * b.transpose() * (J / (RADIUS * RADIUS));
        let m_inv = m_eff.try_inverse().unwrap();
        let (mut v, mut d, mut rng) = (Vector3::zeros(), Vector3::zeros(), seed);
        let mut verdicts = Vec::new();
        for k in 0..8000 {
            if k % 50 == 0 {
                d = Vector3::new(3.0 * uniform(&mut rng), 3.0 * uniform(&mut rng), 2.0 * uniform(&mut rng));
            }
            let sent = mon.probe(&layout, &SVector::<f64, 4>::repeat(TORQUE));
            let mut delivered = sent;
            if k >= 2000 {
                delivered[1] = 0.0;
            }
            let coriolis = Vector3::new(-MASS * v[2] * v[1], MASS * v[2] * v[0], 0.0);
            v += m_inv * (b * delivered / RADIUS - coriolis - viscous * v + d) * DT;
            let w = b.transpose() * v / RADIUS;
            if let Some(k) = mon.update(&v, &w, &sent, DT).newly_failed {
                verdicts.push(k);
            }
        }
        assert_eq!(verdicts, vec![1], "seed {seed}");
    }
}

#[test]
fn bounded_disturbance_alone_raises_nothing() {
    for seed in 1..=20u64 {
        assert_eq!(run::<f64>(30.0, f64::INFINITY, Event::None, seed), None, "seed {seed}");
    }
    assert_eq!(run::<f32>(30.0, f64::INFINITY, Event::None, 7), None);
}

#[test]
fn a_torque_limit_every_motor_shares_is_no_single_failure() {
    for seed in 1..=5u64 {
        // Every wheel delivers 40 % of its command.
        assert_eq!(run::<f64>(12.0, 10.0, Event::Limit(0.4 * TORQUE), seed), None, "seed {seed}");
    }
}

#[test]
fn a_slipping_wheel_holds_the_verdict() {
    // Wheel 1 dies and its encoder says it spins 1 rad/s faster than the body's motion
    // gives it: the deficit is there (found in `dead_wheel_found_within_100_ms`), but a
    // slipping wheel's force is traction-limited, so nothing is declared.
    assert_eq!(run::<f64>(12.0, 10.0, Event::SlipDead(1, 1.0), 3), None);
}

#[test]
fn reset_and_clear_withdraw_the_verdict() {
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, 7.0).unwrap();
    let mut mon = WheelMonitor::new(MonitorConfig::new(MASS, INERTIA), &layout).unwrap();
    assert_eq!(mon.failed(), [false; 4]);
    mon.clear(9); // out of range: ignored
    mon.reset();
    assert_eq!(mon.failed(), [false; 4]);
}

#[test]
fn a_refused_config_names_its_field() {
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, 7.0).unwrap();
    let base = MonitorConfig::<f64>::new(MASS, INERTIA);
    type Edit = fn(&mut MonitorConfig<f64>);
    let cases: [(&str, Edit); 11] = [
        ("mass", |c| c.mass = 0.0),
        ("inertia", |c| c.inertia = f64::NAN),
        ("wheel_inertia", |c| c.wheel_inertia = -1.0),
        ("viscous", |c| c.viscous[(0, 1)] = f64::INFINITY),
        ("rolling_speed", |c| c.rolling_speed = 0.0),
        ("disturbance", |c| c.disturbance[2] = -0.5),
        ("disturbance_hold", |c| c.disturbance_hold = 0.0),
        ("baseline_time", |c| c.baseline_time = c.observer_time),
        ("model_tolerance", |c| c.model_tolerance = f64::NAN),
        ("slip_speed", |c| c.slip_speed = -1.0),
        ("probe", |c| c.probe = f64::NAN),
    ];
    for (field, edit) in cases {
        let mut c = base;
        edit(&mut c);
        let e: MonitorError = WheelMonitor::new(c, &layout).unwrap_err();
        assert_eq!(e.field(), field, "{e}");
    }
}

#[test]
fn non_finite_frames_restart_and_zero_dt_changes_nothing() {
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, 7.0).unwrap();
    let mut mon = WheelMonitor::new(MonitorConfig::new(MASS, INERTIA), &layout).unwrap();
    let v = Vector3::new(0.1, 0.0, 0.0);
    let w = layout.wheel_speeds(&v);
    let t = SVector::<f64, 4>::repeat(0.5);
    for _ in 0..10 {
        mon.update(&v, &w, &t, DT);
    }
    let before = mon;
    let out = mon.update(&v, &w, &t, 0.0);
    assert_eq!(mon, before, "dt = 0 leaves the state as it was");
    assert!(out.newly_failed.is_none());
    let out = mon.update(&Vector3::new(f64::NAN, 0.0, 0.0), &w, &t, DT);
    assert!(out.settling && out.newly_failed.is_none());
}

/// A monitor fed `frames` periods of a steady push with wheel 1 dead from frame 600.
fn feed(mon: &mut WheelMonitor<f64, 4>, layout: &WheelLayout<f64, 4>, from: usize, to: usize) -> Vec<Option<usize>> {
    let cmd = SVector::<f64, 4>::repeat(TORQUE);
    let mut out = Vec::new();
    for k in from..to {
        // A body creeping forward; from frame 600 on it decelerates as a dead wheel 1 would
        // make it (a fixed deficit of its 8 N).
        let a = if k >= 600 { -8.0 / MASS } else { 0.0 };
        let t = k as f64 * DT;
        let vx = 0.3 + a * (t - 0.6).max(0.0);
        let v = Vector3::new(vx, if k >= 600 { -8.0 / MASS * (t - 0.6) } else { 0.0 }, 0.0);
        let w = layout.wheel_speeds(&v);
        out.push(mon.update(&v, &w, &cmd, DT).newly_failed);
    }
    out
}

#[test]
fn a_saved_state_resumes_bit_for_bit_and_a_corrupt_one_is_refused() {
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, 7.0).unwrap();
    let mut a = WheelMonitor::new(MonitorConfig::new(MASS, INERTIA), &layout).unwrap();
    feed(&mut a, &layout, 0, 500);
    let mut buf = [0u8; WheelMonitor::<f64, 4>::STATE_BYTES];
    assert_eq!(a.save(&mut buf), Ok(buf.len()));
    let mut b = WheelMonitor::new(MonitorConfig::new(MASS, INERTIA), &layout).unwrap();
    b.load(&buf).unwrap();
    assert_eq!(a, b);
    assert_eq!(feed(&mut a, &layout, 500, 1500), feed(&mut b, &layout, 500, 1500));
    assert_eq!(a, b);
    // Every single-byte corruption is refused and leaves the monitor as it was.
    let fresh = WheelMonitor::new(MonitorConfig::new(MASS, INERTIA), &layout).unwrap();
    for i in 0..buf.len() {
        let mut bad = buf;
        bad[i] ^= 0x40;
        let mut c = fresh;
        assert!(c.load(&bad).is_err(), "byte {i}");
        assert_eq!(c, fresh, "byte {i}");
    }
    // Wrong length, wheel count and scalar type.
    let mut c = fresh;
    assert!(matches!(c.load(&buf[..buf.len() - 1]), Err(omr_core::PersistError::Truncated { .. })));
    let mut three = WheelMonitor::new(
        MonitorConfig::new(MASS, INERTIA),
        &WheelLayout::<f64, 3>::omni([0.0, 2.0, 4.0], 0.2, RADIUS, 7.0).unwrap(),
    )
    .unwrap();
    assert!(matches!(
        three.load(&buf[..WheelMonitor::<f64, 3>::STATE_BYTES]),
        Err(omr_core::PersistError::SizeMismatch { what: "wheels", .. })
    ));
    let l32 = WheelLayout::<f32, 4>::mecanum(0.25, 0.22, 0.0762, 7.0).unwrap();
    let mut m32 = WheelMonitor::new(MonitorConfig::<f32>::new(90.0, 7.0), &l32).unwrap();
    assert!(matches!(m32.load(&buf), Err(omr_core::PersistError::ScalarMismatch { found: 8, expected: 4 })));
    // A buffer too small to save into.
    assert!(matches!(a.save(&mut [0u8; 8]), Err(omr_core::PersistError::BufferTooSmall { .. })));
}
