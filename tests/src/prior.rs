//! NN-A for the test plant: inverse-dynamics samples of `PlantParams::walker()` along the
//! regime of eq. 35, fitted once with `omr_core::fit::fit` and shared by the tests that
//! start a controller from a prior (`tests/it/pretrained.rs`, `tests/it/regression_prior_dormancy.rs`).
//!
//! The samples: `X = [dv, v, v, q]` with a time `t` uniform over the 100 s period, `q`
//! within 0.15 m / 0.06 rad of `q_d(t)`, `v` within (0.1, 0.1, 0.05) of the reference
//! velocity in the body frame, `dv` within (0.08, 0.08, 0.05) of the reference acceleration
//! (margins that cover the start-up transient); `tau = M dv + C(v) v + D v` written here
//! from the plant's parameters. The fit: 25 neurons, k-means++ centers (10 Lloyd steps),
//! widths 3x the nearest-center distance, the q inputs dropped (`input_scale` 0 on them, 1
//! elsewhere: the dynamics do not depend on the pose), the paper's refinement (rate 0.3,
//! 300 epochs, target 0.01).

use std::sync::OnceLock;

use omr_core::fit::{CenterInit, FitOptions, FitReport, WidthInit, fit, scratch_len};
use omr_core::{INPUTS, Network};

use crate::{PlantParams, Reference, Rng, to_body};

/// Neurons of the fitted prior.
pub const K: usize = 25;

/// Inverse dynamics of the test plant, written from its parameters:
/// `M dv + C(v) v + D v`, `C(v) v = [-m w vy, m w vx, 0]` (see [`crate::Plant`]).
pub fn inverse_dynamics(p: &PlantParams, dv: [f64; 3], v: [f64; 3]) -> [f64; 3] {
    let (m, iz, d) = (p.m, p.iz, p.d);
    [m * dv[0] - m * v[2] * v[1] + d[0] * v[0], m * dv[1] + m * v[2] * v[0] + d[1] * v[1], iz * dv[2] + d[2] * v[2]]
}

/// `n` samples along the regime of eq. 35 (see the module docs).
pub fn samples(p: &PlantParams, seed: u64, n: usize) -> (Vec<[f64; INPUTS]>, Vec<[f64; 3]>) {
    let mut rng = Rng::new(seed);
    let (mut xs, mut ts) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let t = 50.0 * (rng.sym(1.0) + 1.0);
        let (q_d, dq_d, ddq_d) = Reference::PaperLine.at(t);
        let q = [q_d[0] + 0.15 * rng.sym(1.0), q_d[1] + 0.15 * rng.sym(1.0), q_d[2] + 0.06 * rng.sym(1.0)];
        let (vb, ab) = (to_body(q[2], dq_d), to_body(q[2], ddq_d));
        let v = [vb[0] + 0.1 * rng.sym(1.0), vb[1] + 0.1 * rng.sym(1.0), vb[2] + 0.05 * rng.sym(1.0)];
        let dv = [ab[0] + 0.08 * rng.sym(1.0), ab[1] + 0.08 * rng.sym(1.0), ab[2] + 0.05 * rng.sym(1.0)];
        let mut x = [0.0; INPUTS];
        x[..3].copy_from_slice(&dv);
        x[3..6].copy_from_slice(&v);
        x[6..9].copy_from_slice(&v);
        x[9..].copy_from_slice(&q);
        xs.push(x);
        ts.push(inverse_dynamics(p, dv, v));
    }
    (xs, ts)
}

/// `sum ||f_hat - tau||^2 / sum ||tau||^2` on samples, with our own `W^T phi` (std `exp`).
pub fn relative_error(net: &Network<f64, K>, scale: &[f64; INPUTS], xs: &[[f64; INPUTS]], ts: &[[f64; 3]]) -> f64 {
    let (mut e, mut var) = (0.0, 0.0);
    for (x, t) in xs.iter().zip(ts) {
        let phi: Vec<f64> = (0..K)
            .map(|i| {
                let d2: f64 = (0..INPUTS).map(|j| (x[j] * scale[j] - net.centers()[(i, j)]).powi(2)).sum();
                (-d2 / (2.0 * net.widths()[i].powi(2))).exp()
            })
            .collect();
        for k in 0..3 {
            let y: f64 = (0..K).map(|i| net.weights()[(i, k)] * phi[i]).sum();
            e += (y - t[k]).powi(2);
            var += t[k] * t[k];
        }
    }
    e / var
}

/// The fitted NN-A and what the fit reported.
#[derive(Debug)]
pub struct Fitted {
    /// NN-A.
    pub net: Network<f64, K>,
    /// The input scale it was fitted with (q dropped); controllers started from it use it.
    pub scale: [f64; INPUTS],
    /// The fit's own report.
    pub report: FitReport<f64>,
    /// [`relative_error`] on 500 held-out samples (seed 2).
    pub heldout: f64,
}

/// NN-A, fitted once per test binary (2000 samples, seed 1).
pub fn fitted() -> &'static Fitted {
    static FITTED: OnceLock<Fitted> = OnceLock::new();
    FITTED.get_or_init(|| {
        let p = PlantParams::walker();
        let (xs, ts) = samples(&p, 1, 2000);
        let (hx, ht) = samples(&p, 2, 500);
        let mut scale = [1.0; INPUTS];
        scale[9..].fill(0.0);
        let opts = FitOptions {
            input_scale: scale.into(),
            centers: CenterInit::KMeansPlusPlus { seed: 7, iterations: 10 },
            widths: WidthInit::NearestCenter { factor: 3.0 },
            ..FitOptions::default()
        };
        let mut scratch = vec![0.0; scratch_len(K)];
        let (net, report) = fit::<f64, K>(&xs, &ts, &opts, &mut scratch, |_, _| {}).expect("fit");
        let heldout = relative_error(&net, &scale, &hx, &ht);
        eprintln!("fit: {report:?}, held-out relative error {heldout:.4}");
        Fitted { net, scale, report, heldout }
    })
}
