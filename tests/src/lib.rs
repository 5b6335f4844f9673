//! Workspace-level test support: an independent plant, reference trajectories, a bounded
//! random disturbance and a closed-loop runner, shared by `tests/it/closed_loop.rs` and the
//! `paper_fig4` example.
//!
//! Nothing here uses omr-core beyond `Controller::step` and the public getters: the
//! plant, the tracking errors and the filtered error `s` used for the metrics are computed
//! here from the plant's own state, so that the closed loop checks the controller
//! against something it did not compute itself.

pub mod prior;

use omr_core::nalgebra::Vector3;
use omr_core::{Controller, Input};
use std::f64::consts::PI;

/// The seeded generator of the disturbance and the frame rotations, shared with omr-core's tests.
pub use omr_testkit::{Rng, to_body, to_world};

/// The rigid-body parameters of the plant (paper eq. 1 with diagonal viscous friction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantParams {
    /// Mass, kg (robot and user).
    pub m: f64,
    /// Yaw inertia, kg m^2.
    pub iz: f64,
    /// Viscous friction diagonal `D = diag(dx, dy, dphi)`, body frame:
    /// N/(m/s), N/(m/s), N m/(rad/s).
    pub d: [f64; 3],
}

impl PlantParams {
    /// A walker-class robot carrying a user: 80 kg, 10 kg m^2,
    /// D = diag(20, 20, 4).
    pub fn walker() -> Self {
        Self { m: 80.0, iz: 10.0, d: [20.0, 20.0, 4.0] }
    }

    /// The smallest eigenvalue of the world-frame friction matrix
    /// `D_q = J D J^T`: a rotation does not change eigenvalues, so it is `min(diag D)`.
    pub fn d_q_min(&self) -> f64 {
        self.d.iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// The plant, paper eq. 1 in the body frame:
/// `M dv + C(v) v + D v + tau_d = tau`, `dq = J(phi) v`, with `M = diag(m, m, Iz)` and
/// `C(v) v = [-m w vy, m w vx, 0]` (a planar rigid body seen from its own frame),
/// integrated with explicit Euler.
#[derive(Clone, Debug)]
pub struct Plant {
    /// Parameters.
    pub p: PlantParams,
    /// Pose `[x, y, phi]`, world frame.
    pub q: [f64; 3],
    /// Velocity `[vx, vy, w]`, body frame.
    pub v: [f64; 3],
}

impl Plant {
    /// A plant at pose `q`, at rest.
    pub fn new(p: PlantParams, q: [f64; 3]) -> Self {
        Self { p, q, v: [0.0; 3] }
    }

    /// The body acceleration for wrench `tau` and disturbance `tau_d`.
    pub fn accel(&self, tau: [f64; 3], tau_d: [f64; 3]) -> [f64; 3] {
        let PlantParams { m, iz, d } = self.p;
        let [vx, vy, w] = self.v;
        let cv = [-m * w * vy, m * w * vx, 0.0];
        let mass = [m, m, iz];
        let mut a = [0.0; 3];
        for i in 0..3 {
            a[i] = (tau[i] - tau_d[i] - cv[i] - d[i] * self.v[i]) / mass[i];
        }
        a
    }

    /// One explicit Euler step of `dt` seconds.
    pub fn step(&mut self, tau: [f64; 3], tau_d: [f64; 3], dt: f64) {
        let a = self.accel(tau, tau_d);
        let dq = to_world(self.q[2], self.v);
        for i in 0..3 {
            self.q[i] += dt * dq[i];
            self.v[i] += dt * a[i];
        }
    }
}

/// A random bounded disturbance (paper fig. 4): each axis uniform in `[-b_i, b_i]`,
/// redrawn every `hold` seconds, so `||tau_d|| <= ||b||`.
#[derive(Clone, Debug)]
pub struct Disturbance {
    /// Per-axis bound, N, N, N m.
    pub bound: [f64; 3],
    /// How long each draw is held, s.
    pub hold: f64,
    rng: Rng,
    current: [f64; 3],
    /// Index of the hold interval `current` was drawn for.
    interval: Option<u64>,
}

impl Disturbance {
    /// Per-axis bound `b`, redrawn every `hold` seconds, seeded.
    pub fn new(bound: [f64; 3], hold: f64, seed: u64) -> Self {
        Self { bound, hold, rng: Rng::new(seed), current: [0.0; 3], interval: None }
    }

    /// Equal per-axis bounds whose vector norm is `d_b`: `||tau_d|| <= d_b` always.
    pub fn with_norm_bound(d_b: f64, hold: f64, seed: u64) -> Self {
        Self::new([d_b / 3f64.sqrt(); 3], hold, seed)
    }

    /// No disturbance.
    pub fn none() -> Self {
        Self::new([0.0; 3], 1.0, 0)
    }

    /// `||b||`, the bound on `||tau_d||`.
    pub fn norm_bound(&self) -> f64 {
        self.bound.iter().map(|b| b * b).sum::<f64>().sqrt()
    }

    /// The disturbance at time `t` (call with non-decreasing `t`): one draw per interval
    /// `[n hold, (n + 1) hold)` (with a 1e-9 tolerance so that `t = k dt` lands in the
    /// interval it is meant for).
    pub fn at(&mut self, t: f64) -> [f64; 3] {
        let n = (t / self.hold + 1e-9).floor().max(0.0) as u64;
        if self.interval != Some(n) {
            for i in 0..3 {
                self.current[i] = self.bound[i] * self.rng.sym(1.0);
            }
            self.interval = Some(n);
        }
        self.current
    }
}

/// A reference: pose, velocity and acceleration in the world frame, analytic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reference {
    /// The paper's eq. 35: `x = sin(2 pi t / 100)`, `y = 2 sin(2 pi t / 100)`, `phi = 0`
    /// (a straight segment traced back and forth).
    PaperLine,
    /// A figure-eight `x = a sin(w t)`, `y = b sin(2 w t)`, with heading
    /// `phi = h sin(w t)`, `w = 2 pi / period`.
    FigureEight {
        /// x amplitude, m.
        a: f64,
        /// y amplitude, m.
        b: f64,
        /// heading amplitude, rad.
        h: f64,
        /// period, s.
        period: f64,
    },
    /// A fixed set-point (velocity and acceleration zero): nothing excites the network.
    Hold([f64; 3]),
}

impl Reference {
    /// The default figure-eight: 1.5 m by 0.75 m, heading +-pi/2, period 50 s.
    pub fn figure_eight() -> Self {
        Self::FigureEight { a: 1.5, b: 0.75, h: PI / 2.0, period: 50.0 }
    }

    /// `(q_d, dq_d, ddq_d)` at time `t`.
    pub fn at(&self, t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        match *self {
            Self::PaperLine => {
                let w = 2.0 * PI / 100.0;
                let (s, c) = (w * t).sin_cos();
                ([s, 2.0 * s, 0.0], [w * c, 2.0 * w * c, 0.0], [-w * w * s, -2.0 * w * w * s, 0.0])
            }
            Self::Hold(q) => (q, [0.0; 3], [0.0; 3]),
            Self::FigureEight { a, b, h, period } => {
                let w = 2.0 * PI / period;
                let (s1, c1) = (w * t).sin_cos();
                let (s2, c2) = (2.0 * w * t).sin_cos();
                (
                    [a * s1, b * s2, h * s1],
                    [a * w * c1, 2.0 * b * w * c2, h * w * c1],
                    [-a * w * w * s1, -4.0 * b * w * w * s2, -h * w * w * s1],
                )
            }
        }
    }
}

/// Wraps an angle to (-pi, pi] (our own, for the metrics).
pub fn wrap(a: f64) -> f64 {
    a.sin().atan2(a.cos())
}

/// A closed-loop scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The plant.
    pub plant: PlantParams,
    /// Initial pose of the plant (at rest).
    pub q0: [f64; 3],
    /// The reference.
    pub reference: Reference,
    /// The disturbance.
    pub disturbance: Disturbance,
    /// Control and integration period, s.
    pub dt: f64,
    /// Duration, s.
    pub duration: f64,
    /// Metrics "after the transient" start here, s.
    pub transient: f64,
    /// The ultimate `||s||` is the maximum over the last `tail` seconds.
    pub tail: f64,
    /// Record `(t, ||W||_F)` in [`Run::w_trace`] every this many seconds (0: not at all).
    pub trace_every: f64,
}

impl Scenario {
    /// The paper's experiment on the walker: eq. 35, 1 ms, 100 s, the random bounded
    /// disturbance with `||tau_d|| <= d_b` redrawn every 50 ms, starting 0.1 m / 0.05 rad
    /// off the reference.
    pub fn paper(d_b: f64, seed: u64) -> Self {
        Self {
            plant: PlantParams::walker(),
            q0: [0.1, -0.1, 0.05],
            reference: Reference::PaperLine,
            disturbance: Disturbance::with_norm_bound(d_b, 0.05, seed),
            dt: 1e-3,
            duration: 100.0,
            transient: 20.0,
            tail: 20.0,
            trace_every: 0.0,
        }
    }
}

/// What a closed-loop run measured. Errors are computed from the plant's state and
/// the reference, not taken from the controller's output.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// RMS and max of the position error `||(x_d - x, y_d - y)||` over the whole run, m.
    pub pos_rms: f64,
    /// Max position error over the whole run, m.
    pub pos_max: f64,
    /// RMS position error after the transient, m.
    pub pos_rms_after: f64,
    /// Max position error after the transient, m.
    pub pos_max_after: f64,
    /// RMS heading error (wrapped) over the whole run, rad.
    pub heading_rms: f64,
    /// RMS heading error after the transient, rad.
    pub heading_rms_after: f64,
    /// Max |heading error| after the transient, rad.
    pub heading_max_after: f64,
    /// Max `||s||` (world frame, `s = de + lambda e`) over the last `tail` seconds.
    pub s_ultimate: f64,
    /// RMS `||s||` over the last `tail` seconds.
    pub s_rms_tail: f64,
    /// Max `||W||_F` over the run (computed from the weights).
    pub w_max: f64,
    /// `||W||_F` at the end.
    pub w_final: f64,
    /// Max `||tau||` over the run.
    pub tau_max: f64,
    /// Max `||tau_d||` over the run.
    pub tau_d_max: f64,
    /// Steps whose fault flags were not empty.
    pub faulty_steps: usize,
    /// Largest disagreement between the controller's `s` and ours (a cross-check).
    pub s_mismatch: f64,
    /// The steps run.
    pub steps: usize,
    /// `(t, ||W||_F)` every [`Scenario::trace_every`] seconds (empty if 0).
    pub w_trace: Vec<(f64, f64)>,
}

/// The theorem bounds on the ultimate `||s||`, from the run's own values.
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    /// Eq. 31: `zeta W_max^2 / 4 / (D_qmin + Kd_min)`.
    pub eq31: f64,
    /// Eq. 34: `(zeta W_max^2 / 4 + eps_n + d_b) / (D_qmin + Kd_min)`.
    pub eq34: f64,
}

impl Run {
    /// The bounds of eqs. 31 and 34 with this run's `W_max`.
    pub fn bounds<const K: usize>(&self, ctrl: &Controller<f64, K>, plant: &PlantParams) -> Bounds {
        let c = ctrl.config();
        let den = plant.d_q_min() + c.kd.min();
        let leak = c.zeta * self.w_max * self.w_max / 4.0;
        Bounds { eq31: leak / den, eq34: (leak + c.eps_n + c.d_b) / den }
    }
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Runs `ctrl` on the scenario: each period, the controller sees the plant's exact
/// state and the reference at `t`, and the plant integrates one Euler step with the
/// wrench held.
pub fn run_closed_loop<const K: usize>(ctrl: &mut Controller<f64, K>, sc: &Scenario) -> Run {
    let mut plant = Plant::new(sc.plant, sc.q0);
    let mut dist = sc.disturbance.clone();
    let lam = ctrl.config().lam;
    let steps = (sc.duration / sc.dt).round() as usize;
    let mut r = Run { steps, ..Run::default() };
    let trace = if sc.trace_every > 0.0 { ((sc.trace_every / sc.dt).round() as usize).max(1) } else { 0 };
    let (mut n_all, mut n_after, mut n_tail) = (0usize, 0usize, 0usize);
    let (mut pos2, mut pos2_after, mut head2, mut head2_after, mut s2_tail) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..steps {
        let t = k as f64 * sc.dt;
        let (q_d, dq_d, ddq_d) = sc.reference.at(t);
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let input = Input { q: v3(plant.q), v: v3(plant.v), q_d: v3(q_d), dq_d: v3(dq_d), ddq_d: v3(ddq_d) };
        let out = ctrl.step(&input, sc.dt);
        if !out.faults.is_empty() {
            r.faulty_steps += 1;
        }
        // Our own errors.
        let e = [q_d[0] - plant.q[0], q_d[1] - plant.q[1], wrap(q_d[2] - plant.q[2])];
        let dq = to_world(plant.q[2], plant.v);
        let s: Vec<f64> = (0..3).map(|i| dq_d[i] - dq[i] + lam[i] * e[i]).collect();
        let ns = norm(&s);
        r.s_mismatch = r.s_mismatch.max((0..3).map(|i| (out.s[i] - s[i]).abs()).fold(0.0, f64::max));
        let pos = norm(&e[..2]);
        let head = e[2].abs();
        n_all += 1;
        pos2 += pos * pos;
        head2 += head * head;
        r.pos_max = r.pos_max.max(pos);
        if t >= sc.transient {
            n_after += 1;
            pos2_after += pos * pos;
            head2_after += head * head;
            r.pos_max_after = r.pos_max_after.max(pos);
            r.heading_max_after = r.heading_max_after.max(head);
        }
        if t >= sc.duration - sc.tail {
            n_tail += 1;
            s2_tail += ns * ns;
            r.s_ultimate = r.s_ultimate.max(ns);
        }
        let wn = ctrl.weights().iter().map(|w| w * w).sum::<f64>().sqrt();
        r.w_max = r.w_max.max(wn);
        r.w_final = wn;
        if trace > 0 && k % trace == 0 {
            r.w_trace.push((t, wn));
        }
        r.tau_max = r.tau_max.max(out.tau.norm());

        let tau_d = dist.at(t);
        r.tau_d_max = r.tau_d_max.max(norm(&tau_d));
        plant.step([out.tau[0], out.tau[1], out.tau[2]], tau_d, sc.dt);
    }
    r.pos_rms = (pos2 / n_all.max(1) as f64).sqrt();
    r.pos_rms_after = (pos2_after / n_after.max(1) as f64).sqrt();
    r.heading_rms = (head2 / n_all.max(1) as f64).sqrt();
    r.heading_rms_after = (head2_after / n_after.max(1) as f64).sqrt();
    r.s_rms_tail = (s2_tail / n_tail.max(1) as f64).sqrt();
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The references' derivatives are the derivatives: central differences agree.
    #[test]
    fn reference_derivatives_match_central_differences() {
        let h = 1e-4;
        for r in [Reference::PaperLine, Reference::figure_eight()] {
            for i in 0..200 {
                let t = i as f64 * 0.37;
                let (_, dq, ddq) = r.at(t);
                let (qp, dqp, _) = r.at(t + h);
                let (qm, dqm, _) = r.at(t - h);
                for k in 0..3 {
                    assert!(((qp[k] - qm[k]) / (2.0 * h) - dq[k]).abs() < 1e-7, "{r:?} t {t}");
                    assert!(((dqp[k] - dqm[k]) / (2.0 * h) - ddq[k]).abs() < 1e-7, "{r:?} t {t}");
                }
            }
        }
    }

    /// The plant conserves kinetic energy without friction or input (the Coriolis term
    /// does no work), and friction dissipates it.
    #[test]
    fn plant_coriolis_does_no_work_and_friction_dissipates() {
        let energy = |p: &Plant| 0.5 * (p.p.m * (p.v[0] * p.v[0] + p.v[1] * p.v[1]) + p.p.iz * p.v[2] * p.v[2]);
        let mut p = Plant::new(PlantParams { m: 80.0, iz: 10.0, d: [0.0; 3] }, [0.0; 3]);
        p.v = [0.5, -0.3, 0.8];
        let a = p.accel([0.0; 3], [0.0; 3]);
        // Power of the Coriolis forces: M a . v = 0 exactly in continuous time.
        let power = 80.0 * (a[0] * p.v[0] + a[1] * p.v[1]) + 10.0 * a[2] * p.v[2];
        assert!(power.abs() < 1e-12);
        let e0 = energy(&p);
        for _ in 0..1000 {
            p.step([0.0; 3], [0.0; 3], 1e-4);
        }
        assert!((energy(&p) - e0).abs() < 1e-4 * e0, "Euler drift only");
        p.p.d = [20.0, 20.0, 4.0];
        let e1 = energy(&p);
        p.step([0.0; 3], [0.0; 3], 1e-3);
        assert!(energy(&p) < e1);
    }

    /// A body moving straight in its own frame goes the right way in the world.
    #[test]
    fn plant_moves_along_its_heading() {
        let mut p = Plant::new(PlantParams::walker(), [0.0, 0.0, PI / 2.0]);
        p.v = [1.0, 0.0, 0.0];
        p.step([20.0, 0.0, 0.0], [0.0; 3], 0.01); // thrust balances friction
        assert!(p.q[0].abs() < 1e-12 && (p.q[1] - 0.01).abs() < 1e-12);
        assert!((p.v[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn disturbance_is_bounded_held_and_varied() {
        let mut d = Disturbance::with_norm_bound(5.0, 0.05, 3);
        assert!((d.norm_bound() - 5.0).abs() < 1e-12);
        let mut seen = Vec::new();
        for k in 0..10_000 {
            let t = k as f64 * 1e-3;
            let x = d.at(t);
            assert!(norm(&x) <= 5.0);
            if k % 50 != 0 {
                assert_eq!(Some(&x), seen.last(), "held for 50 ms");
            }
            seen.push(x);
        }
        let distinct = seen.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(distinct >= 190, "redrawn every 50 ms: {distinct}");
    }
}
