//! Persistence across a reboot with dormancy on: a controller saved at an arbitrary
//! point of a closed loop and loaded into a fresh one resumes bit-identically.
//!
//! The loop: `Config::improved()` (dormancy with novelty, PD assist fading, leak toward
//! a prior that is non-zero on a third of the rows, divergence monitor) driving, through `step_with_wheels` and a mecanum
//! layout whose torque limit is reached in the first second (so the anti-windup memory is
//! live), a rigid body written here (`m (dv + w x v) = F`, `I dw = Mz`, viscous friction,
//! explicit Euler at 1 kHz, a bounded disturbance) along a figure-eight. The
//! uninterrupted run records every input and output. For each of several save points
//! (in the saturated start, inside the PD fade, just after a neuron fell asleep, late),
//! a fresh controller of the same config loads the saved bytes and is fed the recorded
//! inputs: every field of every output and of every wheel allocation of the next
//! `N` steps is bit-identical to the uninterrupted run, and at the end both save the same
//! bytes. The windows are checked to contain what makes the test able to fail: sleeping
//! neurons at the save, neurons falling asleep, waking or placed inside the windows, a
//! save just before a step whose learning the anti-windup memory holds; each piece of
//! the state left out of the load (saturation memory, stamps, leak target, used flags,
//! wake cursor, `||W||^2`) was checked to make this test fail.
//! f32 and f64, K = 25 and 100.

use omr_core::nalgebra::Vector3;
use omr_core::{Allocation, Config, Controller, Faults, Input, Network, Output, Real, WheelLayout};

/// Steps compared after each load.
const N: usize = 2500;
/// Steps of the uninterrupted run: 9 s at 1 kHz.
const STEPS: usize = 9000;
const DT: f64 = 0.001;

fn bits<T: Real>(x: T) -> u64 {
    x.to_f64().to_bits()
}

/// Every field of a step's output and of its allocation, as bits.
fn record<T: Real, const W: usize>(o: &Output<T>, a: &Allocation<T, W>) -> Vec<u64> {
    let mut v = Vec::with_capacity(48);
    for x in [&o.tau, &o.network, &o.feedback, &o.robust, &o.pd, &o.e, &o.de, &o.s, &o.s_b, &a.wrench] {
        v.extend(x.iter().map(|&x| bits(x)));
    }
    v.extend(a.torques.iter().map(|&x| bits(x)));
    v.extend([bits(a.scale), bits(o.w_norm), bits(o.dt_used), o.awake as u64, u64::from(o.faults.bits())]);
    v
}

fn saved<T: Real, const K: usize>(c: &Controller<T, K>) -> Vec<u8> {
    let mut buf = vec![0u8; Controller::<T, K>::STATE_BYTES];
    assert_eq!(c.save(&mut buf), Ok(buf.len()));
    buf
}

/// The figure-eight: x = 0.8 sin(w t), y = 0.4 sin(2 w t), phi = 0.5 sin(w t), with
/// its first and second derivatives.
fn reference(t: f64) -> [[f64; 3]; 3] {
    let w = 2.0 * std::f64::consts::PI / 12.0;
    let (s1, c1) = (w * t).sin_cos();
    let (s2, c2) = (2.0 * w * t).sin_cos();
    [
        [0.8 * s1, 0.4 * s2, 0.5 * s1],
        [0.8 * w * c1, 0.8 * w * c2, 0.5 * w * c1],
        [-0.8 * w * w * s1, -1.6 * w * w * s2, -0.5 * w * w * s1],
    ]
}

struct Run<T: Real> {
    inputs: Vec<Input<T>>,
    records: Vec<Vec<u64>>,
    /// Saved bytes before each step.
    saves: Vec<(usize, Vec<u8>)>,
    awake: Vec<usize>,
    saturated: Vec<bool>,
    /// Steps whose learning was held by the anti-windup memory of the step before.
    held: Vec<bool>,
}

fn layout<T: Real>() -> WheelLayout<T, 4> {
    // Wheels of 0.1 m at (+-0.3, +-0.25) m, 6 N m each: 60 N per wheel at the ground.
    WheelLayout::mecanum(T::of(0.3), T::of(0.25), T::of(0.1), T::of(6.0)).expect("valid layout")
}

fn t3<T: Real>(x: [f64; 3]) -> Vector3<T> {
    Vector3::new(T::of(x[0]), T::of(x[1]), T::of(x[2]))
}

/// A prior with non-zero weights on every third row (the plain law adapted for 2 s on the
/// reference with a made-up tracking error, then the other rows zeroed): those rows are
/// pinned (never masked, asleep or re-placed), the others are the pool dormancy works on.
fn prior<T: Real, const K: usize>() -> Network<T, K> {
    let mut a = Controller::<T, K>::new(Config { seed: 3, ..Config::paper() }).expect("valid config");
    for k in 0..2000 {
        let t = k as f64 * DT;
        let [qd, dqd, ddqd] = reference(t);
        let off = [0.05 * (3.0 * t).sin(), 0.04 * (2.0 * t).cos(), 0.02];
        let q = core::array::from_fn(|j| qd[j] + off[j]);
        a.step(&Input { q: t3(q), v: t3([0.0; 3]), q_d: t3(qd), dq_d: t3(dqd), ddq_d: t3(ddqd) }, T::of(DT));
    }
    let mut w = *a.weights();
    for r in (0..K).filter(|r| r % 3 != 0) {
        w.set_row(r, &omr_core::nalgebra::RowVector3::zeros());
    }
    a.set_weights(&w).expect("a smaller norm");
    assert!(a.weight_norm() > T::of(1.0));
    a.network().clone()
}

/// The uninterrupted closed loop; saves the state before the steps in `at`.
fn run<T: Real, const K: usize>(at: &[usize]) -> Run<T> {
    let (m, iz, d) = (40.0, 4.0, [15.0, 15.0, 2.0]);
    let wheels = layout::<T>();
    let mut c = Controller::<T, K>::from_prior(Config::improved(), prior()).expect("valid config and prior");
    // Start 0.2 m and 0.1 rad off the reference, at rest.
    let (mut q, mut v) = ([0.2, -0.2, 0.1], [0.0f64; 3]);
    let mut dist = [0.0; 3];
    let mut lcg = 0x2545_f491_4f6c_dd1du64;
    let mut out =
        Run { inputs: vec![], records: vec![], saves: vec![], awake: vec![], saturated: vec![], held: vec![] };
    for k in 0..STEPS {
        if at.contains(&k) {
            out.saves.push((k, saved(&c)));
        }
        let t = k as f64 * DT;
        let [qd, dqd, ddqd] = reference(t);
        let input = Input { q: t3(q), v: t3(v), q_d: t3(qd), dq_d: t3(dqd), ddq_d: t3(ddqd) };
        let (o, a) = c.step_with_wheels(&input, T::of(DT), &wheels);
        out.inputs.push(input);
        out.records.push(record(&o, &a));
        out.awake.push(o.awake);
        out.saturated.push(a.saturated());
        out.held.push(o.faults.contains(Faults::ANTI_WINDUP));
        // A disturbance of up to 4 N / 4 N / 0.5 N m, redrawn every 50 ms.
        if k % 50 == 0 {
            for (j, b) in [4.0, 4.0, 0.5].iter().enumerate() {
                lcg = lcg.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                dist[j] = b * ((lcg >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0);
            }
        }
        // The plant gets the wrench the wheels deliver, in the body frame.
        let f: [f64; 3] = core::array::from_fn(|j| a.wrench[j].to_f64() + dist[j]);
        let dv = [
            f[0] / m - d[0] / m * v[0] + v[2] * v[1],
            f[1] / m - d[1] / m * v[1] - v[2] * v[0],
            (f[2] - d[2] * v[2]) / iz,
        ];
        let (s, co) = q[2].sin_cos();
        q = [q[0] + DT * (co * v[0] - s * v[1]), q[1] + DT * (s * v[0] + co * v[1]), q[2] + DT * v[2]];
        v = core::array::from_fn(|j| v[j] + DT * dv[j]);
    }
    out
}

fn resumes_bit_identically<T: Real, const K: usize>() {
    // Points: before the last step of the saturated start whose learning the anti-windup
    // memory holds (so the memory must survive the load), just after the first neuron
    // falls asleep, inside the PD fade, and after it.
    let probe = run::<T, K>(&[]);
    let first_sleep = (1..STEPS).find(|&k| probe.awake[k] < probe.awake[k - 1]).expect("some neuron falls asleep");
    let held = (1..1000).rev().find(|&k| probe.held[k]).expect("the start saturates and holds learning");
    let at = [held, first_sleep + 1, 2345, 6400];
    // Saved before the first step of each window and after its last.
    let both: Vec<usize> = at.iter().flat_map(|&k| [k, k + N]).collect();
    let full = run::<T, K>(&both);
    assert_eq!(full.records, probe.records, "the closed loop is deterministic");
    let save_at = |k: usize| &full.saves.iter().find(|(j, _)| *j == k).expect("saved there").1;
    let wheels = layout::<T>();
    let (mut asleep_at_save, mut sleeps, mut wakes) = (0, 0, 0);
    for &k in &at {
        let bytes = save_at(k);
        let window = k..k + N;
        // What the window holds, so that the comparison can fail.
        let aw = &full.awake[window.clone()];
        if full.awake[k - 1] < K {
            asleep_at_save += 1;
        }
        let falls = aw.windows(2).filter(|w| w[1] < w[0]).count();
        let rises = aw.windows(2).filter(|w| w[1] > w[0]).count();
        assert!(rises > 0, "save at {k}: no neuron wakes or is placed in the window");
        (sleeps, wakes) = (sleeps + falls, wakes + rises);

        // A fresh controller: zero weights on its own random centers until the load.
        let mut b = Controller::<T, K>::new(Config::improved()).expect("valid config");
        b.load(bytes).unwrap_or_else(|e| panic!("save at {k}: {e}"));
        let resaved = saved(&b);
        assert_eq!(b.awake(), full.awake[k - 1], "save at {k}: awake count");
        for i in window {
            let (o, a) = b.step_with_wheels(&full.inputs[i], T::of(DT), &wheels);
            assert_eq!(record(&o, &a), full.records[i], "save at {k}: step {i} ({} after the load) differs", i - k);
        }
        // And the whole state agrees at the end of the window, and right after the load.
        assert!(saved(&b) == *save_at(k + N), "save at {k}: the states differ after the window");
        assert!(resaved == *bytes, "save at {k}: the loaded state saves other bytes");
    }
    assert!(asleep_at_save >= 3, "saves with neurons asleep: {asleep_at_save}");
    assert!(sleeps >= 3 && wakes >= 10, "steps in the windows where neurons fell asleep {sleeps}, woke {wakes}");
    assert!(full.saturated[held - 1] && full.held[held], "the first point follows a saturated step");
}

#[test]
fn f64_k25() {
    resumes_bit_identically::<f64, 25>();
}

#[test]
fn f32_k25() {
    resumes_bit_identically::<f32, 25>();
}

#[test]
fn f64_k100() {
    resumes_bit_identically::<f64, 100>();
}

#[test]
fn f32_k100() {
    resumes_bit_identically::<f32, 100>();
}
