//! Offline fitting of NN-A reproduces a known inverse-dynamics model on held-out samples.

use omr_core::INPUTS;
use omr_core::fit::{CenterInit, FitOptions, WidthInit, fit, scratch_len};

/// Inverse dynamics of a planar rigid body (paper eq. 1, body frame), written here
/// independently: `tau = M dv + C(v) v + D v`.
fn inverse_dynamics(dv: [f64; 3], v: [f64; 3]) -> [f64; 3] {
    let (m, iz) = (80.0, 10.0);
    let d = [25.0, 25.0, 4.0];
    [m * dv[0] - m * v[2] * v[1] + d[0] * v[0], m * dv[1] + m * v[2] * v[0] + d[1] * v[1], iz * dv[2] + d[2] * v[2]]
}

/// Samples along the regime of the paper's scenario: slow motion, small accelerations.
fn samples(seed: u64, n: usize) -> (Vec<[f64; INPUTS]>, Vec<[f64; 3]>) {
    let mut s = seed;
    let mut u = move || {
        // splitmix64
        s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (mut xs, mut ts) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let dv = [0.5 * u(), 0.5 * u(), 0.3 * u()];
        let v = [0.5 * u(), 0.5 * u(), 0.3 * u()];
        let q = [u(), 2.0 * u(), 0.2 * u()];
        let mut x = [0.0; INPUTS];
        x[..3].copy_from_slice(&dv);
        x[3..6].copy_from_slice(&v);
        x[6..9].copy_from_slice(&v);
        x[9..].copy_from_slice(&q);
        xs.push(x);
        ts.push(inverse_dynamics(dv, v));
    }
    (xs, ts)
}

fn heldout_error<const K: usize>(net: &omr_core::Network<f64, K>, xs: &[[f64; INPUTS]], ts: &[[f64; 3]]) -> f64 {
    // Independent evaluation of W^T phi with std exp.
    let (mut e, mut var) = (0.0, 0.0);
    for (x, t) in xs.iter().zip(ts) {
        for k in 0..3 {
            let mut y = 0.0;
            for i in 0..K {
                let d2: f64 = (0..INPUTS).map(|j| (x[j] - net.centers()[(i, j)]).powi(2)).sum();
                y += net.weights()[(i, k)] * (-d2 / (2.0 * net.widths()[i].powi(2))).exp();
            }
            e += (y - t[k]).powi(2);
            var += t[k] * t[k];
        }
    }
    e / var
}

fn scaled(xs: &[[f64; INPUTS]], scale: &[f64; INPUTS]) -> Vec<[f64; INPUTS]> {
    xs.iter().map(|x| core::array::from_fn(|j| x[j] * scale[j])).collect()
}

/// The paper's options (random centers in [-1, 1]^12, widths 1, 25 neurons, rate 0.3,
/// 300 epochs, target 0.01) on all 12 inputs: the fit is coarse (measured: 0.21 of the
/// targets' energy left on held-out samples, release build) but the refinement never
/// raises the error and the fit explains most of the torque.
#[test]
fn paper_options_fit_and_refinement_never_raises_the_error() {
    let (xs, ts) = samples(1, 1000);
    let (hx, ht) = samples(2, 300);
    let mut scratch = vec![0.0; scratch_len(25)];
    let mut errors = Vec::new();
    let (net, report) =
        fit::<f64, 25>(&xs, &ts, &FitOptions::default(), &mut scratch, |e, err| errors.push((e, err))).unwrap();
    let h = heldout_error(&net, &hx, &ht);
    println!("{report:?} held-out {h}");
    assert_eq!(errors.len(), report.epochs + 1);
    assert_eq!(errors[0].1, report.least_squares_error);
    for w in errors.windows(2) {
        assert!(w[1].1 <= w[0].1, "error rose: {w:?}");
    }
    assert!(report.final_error <= report.least_squares_error);
    // Zero weights leave all of the energy (1.0); the fit must remove most of it.
    assert!(h < 0.35, "held-out relative error {h}");
}

/// k-means++ centers, widths twice the nearest-center distance, and only the inputs the
/// dynamics depend on (dv_r, v_r): measured 0.013 held-out relative error at K = 25.
#[test]
fn kmeans_and_nearest_widths_fit_the_inverse_dynamics() {
    let (xs, ts) = samples(3, 1000);
    let (hx, ht) = samples(4, 300);
    let mut scale = [1.0; INPUTS];
    scale[6..].fill(0.0);
    let mut scratch = vec![0.0; scratch_len(25)];
    let opts = FitOptions {
        input_scale: scale.into(),
        centers: CenterInit::KMeansPlusPlus { seed: 7, iterations: 10 },
        widths: WidthInit::NearestCenter { factor: 2.0 },
        ..FitOptions::default()
    };
    let (net, report) = fit::<f64, 25>(&xs, &ts, &opts, &mut scratch, |_, _| {}).unwrap();
    let h = heldout_error(&net, &scaled(&hx, &scale), &ht);
    println!("{report:?} held-out {h}");
    assert!(h < 0.03, "held-out relative error {h}");
}
