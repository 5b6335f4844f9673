//! The wheel monitor's null-space probe (`WheelMonitor::probe`) checked against an
//! independent computation: the null vector of `B` by cofactors (four wheels), the bound
//! per wheel from the module docs' formula, and a brute-force search for a smaller probe.
//! The body never feels it, every wheel gets its target, no smaller probe would do, the
//! limits hold, and it is off where the docs say. `f32` and `f64`.

use omr_core::nalgebra::{Matrix3, SVector, Vector3};
use omr_core::{MonitorConfig, Real, WheelLayout, WheelMonitor};

const RADIUS: f64 = 0.0762;
const TORQUE_MAX: f64 = 7.0;
const DT: f64 = 0.001;

/// xorshift64*: a uniform in `[-1, 1)`.
fn uniform(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    let x = state.wrapping_mul(0x2545_f491_4f6c_dd1d);
    (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn layouts<T: Real>() -> [WheelLayout<T, 4>; 2] {
    let (r, tm) = (T::of(RADIUS), T::of(TORQUE_MAX));
    [
        WheelLayout::mecanum(T::of(0.25), T::of(0.22), r, tm).unwrap(),
        // An irregular omni layout: the null vector's entries differ.
        WheelLayout::omni([0.3, 1.9, 3.4, 5.0].map(T::of), T::of(0.21), r, tm).unwrap(),
    ]
}

/// `B`'s null vector by cofactors, `n_i = (-1)^i det(B without column i)`, in f64.
fn null_by_cofactors(b: &[[f64; 4]; 3]) -> [f64; 4] {
    core::array::from_fn(|i| {
        let cols: Vec<usize> = (0..4).filter(|&c| c != i).collect();
        let m = Matrix3::from_fn(|r, c| b[r][cols[c]]);
        if i % 2 == 0 { m.determinant() } else { -m.determinant() }
    })
}

/// The probe's target per wheel, `2.5` times the bound of the module docs:
/// `sum_i |b_ki| d_i / |b_k|^2 (1 + 3 / sqrt(3 n))`, `n = 0.5 / 0.05`.
fn targets(b: &[[f64; 4]; 3]) -> [f64; 4] {
    let d = [3.0, 3.0, 2.0];
    let margin = 1.0 + 3.0 / (3.0f64 * 10.0).sqrt();
    core::array::from_fn(|k| {
        let reach: f64 = (0..3).map(|i| b[i][k].abs() * d[i]).sum();
        let n2: f64 = (0..3).map(|i| b[i][k] * b[i][k]).sum();
        2.5 * reach / n2 * margin
    })
}

fn matrix<T: Real>(l: &WheelLayout<T, 4>) -> [[f64; 4]; 3] {
    core::array::from_fn(|r| core::array::from_fn(|c| l.matrix()[(r, c)].to_f64()))
}

fn invisible_sufficient_and_smallest<T: Real>(tol: f64) {
    for layout in layouts::<T>() {
        let mon = WheelMonitor::new(MonitorConfig::new(T::of(90.0), T::of(7.0)), &layout).unwrap();
        let b = matrix(&layout);
        let n = null_by_cofactors(&b);
        let target = targets(&b);
        let mut rng = 11u64;
        for case in 0..300 {
            // Rim forces within +-8 N: the range where a passive test cannot be sure.
            let asked: [f64; 4] = core::array::from_fn(|_| 8.0 * uniform(&mut rng));
            let t = SVector::<T, 4>::from_fn(|i, _| T::of(asked[i] * RADIUS));
            let sent = mon.probe(&layout, &t);
            let f: [f64; 4] = core::array::from_fn(|i| sent[i].to_f64() / RADIUS);
            let fa: [f64; 4] = core::array::from_fn(|i| t[i].to_f64() / RADIUS);
            // The added forces lie on the null vector: the body feels nothing.
            let k = (0..4).max_by(|&a, &c| n[a].abs().total_cmp(&n[c].abs())).unwrap();
            let alpha = (f[k] - fa[k]) / n[k];
            for i in 0..4 {
                assert!((f[i] - fa[i] - alpha * n[i]).abs() <= tol * 20.0, "case {case}: wheel {i} off the null line");
            }
            let felt = layout.wrench(&sent) - layout.wrench(&t);
            assert!(felt.iter().all(|x| x.to_f64().abs() <= tol * 20.0), "case {case}: body feels {felt:?}");
            // Every wheel at its target, within 90 % of the limit.
            for i in 0..4 {
                assert!(f[i].abs() >= target[i] * (1.0 - tol), "case {case}: wheel {i} {} < {}", f[i], target[i]);
                assert!(sent[i].to_f64().abs() <= 0.9 * TORQUE_MAX * (1.0 + tol), "case {case}: wheel {i}");
            }
            // No smaller probe along the same line would do.
            let meets = |a: f64| (0..4).all(|i| (fa[i] + a * n[i]).abs() >= target[i] * (1.0 + 1e-3));
            for j in 0..=2000 {
                let a = alpha * (j as f64 / 1000.0 - 1.0);
                if a.abs() < alpha.abs() * (1.0 - 1e-3) {
                    assert!(!meets(a), "case {case}: {a} would do, the probe sent {alpha}");
                }
            }
        }
    }
}

#[test]
fn the_probe_is_invisible_sufficient_and_the_smallest_f64() {
    invisible_sufficient_and_smallest::<f64>(1e-9);
}

#[test]
fn the_probe_is_invisible_sufficient_and_the_smallest_f32() {
    invisible_sufficient_and_smallest::<f32>(1e-5);
}

#[test]
fn the_probe_keeps_every_wheel_within_the_limit_when_the_target_is_out_of_reach() {
    // Limit 1 N m (13 N rim force): 90 % of it is below the mecanum targets (about 12 N)
    // plus what the command already asks. The probe does what it can and no more.
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, 1.0).unwrap();
    let mon = WheelMonitor::new(MonitorConfig::new(90.0, 7.0), &layout).unwrap();
    let mut rng = 5u64;
    for _ in 0..200 {
        let t = SVector::<f64, 4>::from_fn(|_, _| 0.5 * uniform(&mut rng));
        let sent = mon.probe(&layout, &t);
        assert!(sent.iter().all(|x| x.abs() <= 0.9 + 1e-12), "{sent:?}");
        assert!((layout.wrench(&sent) - layout.wrench(&t)).norm() < 1e-9);
    }
}

#[test]
fn the_probe_is_off_where_the_docs_say() {
    let mecanum = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, TORQUE_MAX).unwrap();
    let t = SVector::<f64, 4>::new(0.1, -0.05, 0.2, 0.0);
    let on = WheelMonitor::new(MonitorConfig::new(90.0, 7.0), &mecanum).unwrap();
    assert_ne!(on.probe(&mecanum, &t), t, "on by default");
    // `probe = 0`.
    let mut cfg = MonitorConfig::new(90.0, 7.0);
    cfg.probe = 0.0;
    assert_eq!(WheelMonitor::new(cfg, &mecanum).unwrap().probe(&mecanum, &t), t);
    // A wheel unavailable in the layout the torques came from.
    let three_of_four = mecanum.with_available([true, false, true, true]).unwrap();
    assert_eq!(on.probe(&three_of_four, &t), t);
    // Three wheels: no null space.
    let omni3 = WheelLayout::<f64, 3>::omni([0.0, 2.1, 4.2], 0.2, RADIUS, TORQUE_MAX).unwrap();
    let m3 = WheelMonitor::new(MonitorConfig::new(90.0, 7.0), &omni3).unwrap();
    let t3 = SVector::<f64, 3>::new(0.1, -0.2, 0.3);
    assert_eq!(m3.probe(&omni3, &t3), t3);
    // A torque beyond 90 % of the limit, or not finite.
    let near = SVector::<f64, 4>::new(0.95 * TORQUE_MAX, 0.0, 0.0, 0.0);
    assert_eq!(on.probe(&mecanum, &near), near);
    let nan = SVector::<f64, 4>::new(f64::NAN, 0.0, 0.0, 0.0);
    assert!(on.probe(&mecanum, &nan)[0].is_nan());
}

#[test]
fn the_probe_rests_for_a_baseline_time_after_a_slip() {
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, TORQUE_MAX).unwrap();
    let mut mon = WheelMonitor::new(MonitorConfig::new(90.0, 7.0), &layout).unwrap();
    let v = Vector3::new(0.2, 0.0, 0.0);
    let rolling = layout.wheel_speeds(&v);
    let t = SVector::<f64, 4>::repeat(0.1);
    for _ in 0..10 {
        mon.update(&v, &rolling, &t, DT);
    }
    assert_ne!(mon.probe(&layout, &t), t);
    // Wheel 2 spins 1 rad/s beyond the rolling speed for one period.
    let mut slipping = rolling;
    slipping[2] += 1.0;
    assert!(mon.update(&v, &slipping, &t, DT).slipping);
    let mut rested = 0;
    while mon.probe(&layout, &t) == t {
        mon.update(&v, &rolling, &t, DT);
        rested += 1;
        assert!(rested < 1000, "the probe never came back");
    }
    // 0.5 s at 1 ms (within one period of round-off in the countdown).
    assert!((499..=501).contains(&rested), "rested {rested} periods");
}

#[test]
fn the_probe_keeps_to_the_side_it_was_sent_on() {
    // A dead wheel's missing force turns round when the probe changes side: the probe
    // keeps to the side of the torques `update` was last told, while that side reaches the
    // target; a fresh monitor takes the smaller side.
    let layout = WheelLayout::<f64, 4>::mecanum(0.25, 0.22, RADIUS, TORQUE_MAX).unwrap();
    let n = null_by_cofactors(&matrix(&layout));
    let side =
        |t: &SVector<f64, 4>, sent: &SVector<f64, 4>| (0..4).map(|i| (sent[i] - t[i]) * n[i]).sum::<f64>().signum();
    let fresh = WheelMonitor::new(MonitorConfig::new(90.0, 7.0), &layout).unwrap();
    let v = Vector3::new(0.2, 0.0, 0.0);
    let w = layout.wheel_speeds(&v);
    let mut rng = 3u64;
    let mut checked = 0;
    for _ in 0..200 {
        let a = SVector::<f64, 4>::from_fn(|_, _| 0.6 * uniform(&mut rng));
        let b = SVector::<f64, 4>::from_fn(|_, _| 0.6 * uniform(&mut rng));
        let (sa, sb) = (fresh.probe(&layout, &a), fresh.probe(&layout, &b));
        if side(&a, &sa) == side(&b, &sb) {
            continue;
        }
        // Told that `a` went out with its probe, the monitor probes `b` on `a`'s side.
        let mut m = fresh;
        m.update(&v, &w, &sa, DT);
        m.update(&v, &w, &sa, DT);
        let kept = m.probe(&layout, &b);
        assert_eq!(side(&b, &kept), side(&a, &sa), "a {a:?} b {b:?}");
        assert!((layout.wrench(&kept) - layout.wrench(&b)).norm() < 1e-9);
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} pairs changed side");
}
