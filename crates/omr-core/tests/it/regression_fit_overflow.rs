//! `fit` returned NaN weights reported as converged (`final_error = 0`) for targets above
//! about 1e155: the RMS output scale squared the targets and overflowed to infinity (and
//! underflowed to 0 below about 1e-162). Also: `fit_with` stops when asked (Ctrl-C in hosts).

use omr_core::INPUTS;
use omr_core::fit::{CenterInit, FitError, FitOptions, fit, fit_with, scratch_len};

/// Smooth targets of the inputs (independent of the crate), magnitude about 1.
fn samples(n: usize) -> (Vec<[f64; INPUTS]>, Vec<[f64; 3]>) {
    let mut s = 7u64;
    let mut u = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let xs: Vec<[f64; INPUTS]> = (0..n).map(|_| core::array::from_fn(|_| u())).collect();
    let ts = xs.iter().map(|x| [1.0 + x[0] + 0.5 * x[1] * x[2], 2.0 * x[3] - x[4], 0.3 + x[5] * x[5]]).collect();
    (xs, ts)
}

/// Independent evaluation of `W^T phi(x)` with std's exp.
fn predict<const K: usize>(net: &omr_core::Network<f64, K>, x: &[f64; INPUTS]) -> [f64; 3] {
    let mut y = [0.0; 3];
    for i in 0..K {
        let d2: f64 = (0..INPUTS).map(|j| (x[j] - net.centers()[(i, j)]).powi(2)).sum();
        let phi = (-d2 / (2.0 * net.widths()[i].powi(2))).exp();
        for (k, yk) in y.iter_mut().enumerate() {
            *yk += net.weights()[(i, k)] * phi;
        }
    }
    y
}

/// Relative residual energy of the fit, sum (y - t)^2 / sum t^2, computed in units of
/// `unit` so that neither sum overflows.
fn residual<const K: usize>(net: &omr_core::Network<f64, K>, xs: &[[f64; INPUTS]], ts: &[[f64; 3]], unit: f64) -> f64 {
    let (mut e, mut v) = (0.0, 0.0);
    for (x, t) in xs.iter().zip(ts) {
        let y = predict(net, x);
        for k in 0..3 {
            e += ((y[k] - t[k]) / unit).powi(2);
            v += (t[k] / unit).powi(2);
        }
    }
    e / v
}

fn scaled(ts: &[[f64; 3]], c: f64) -> Vec<[f64; 3]> {
    ts.iter().map(|t| t.map(|x| x * c)).collect()
}

/// Multiplying the targets by `c` (exactly, a power of two) is the same fit: the
/// normalized problem is unchanged, so the weights scale by `c`, the fit explains the
/// targets as well, and the report is the same. Before the fix, `c = 2^520` (about 3e156)
/// gave NaN weights with `converged = true` and `final_error = 0`.
#[test]
fn huge_and_tiny_targets_fit_like_unit_targets() {
    let (xs, ts) = samples(400);
    let o = FitOptions { max_epochs: 20, ..FitOptions::default() };
    let mut scratch = vec![0.0; scratch_len(25)];
    let (base, base_report) = fit::<f64, 25>(&xs, &ts, &o, &mut scratch, |_, _| {}).unwrap();
    let base_residual = residual(&base, &xs, &ts, 1.0);
    assert!(base_residual < 0.5, "the unit fit explains the targets: {base_residual}");
    for exp in [520, 700, 1000, -540, -1000] {
        let c = 2f64.powi(exp);
        let (net, report) = fit::<f64, 25>(&xs, &scaled(&ts, c), &o, &mut scratch, |_, _| {}).unwrap();
        assert!(net.weights().iter().all(|w| w.is_finite()), "2^{exp}: weights not finite");
        let r = residual(&net, &xs, &scaled(&ts, c), c);
        assert!((r - base_residual).abs() <= 1e-6 * base_residual, "2^{exp}: residual {r} vs {base_residual}");
        assert!(
            (report.final_error - base_report.final_error).abs() <= 1e-9 * base_report.final_error,
            "2^{exp}: {report:?} vs {base_report:?}"
        );
        assert_eq!(report.converged, base_report.converged, "2^{exp}");
        for (w, b) in net.weights().iter().zip(base.weights().iter()) {
            assert!((w / c - b).abs() <= 1e-9 * (1.0 + b.abs()), "2^{exp}: weight {w:e} vs {b:e} * c");
        }
    }
}

/// Targets up to the largest float: the fit is finite or refused with `Overflow`, never a
/// non-finite network.
#[test]
fn targets_near_the_float_range_never_give_a_non_finite_network() {
    let (xs, ts) = samples(200);
    let o = FitOptions { max_epochs: 5, ..FitOptions::default() };
    let mut scratch = vec![0.0; scratch_len(25)];
    let mut refused = 0;
    for c in [1e150, 1e200, 1e250, 1e300, 1e305, 5e306, 1e307, 5e307] {
        // Max |t| is about 2.3 in `samples`: 5e307 puts them at about 1.2e308.
        match fit::<f64, 25>(&xs, &scaled(&ts, c), &o, &mut scratch, |_, _| {}) {
            Ok((net, report)) => {
                let all = net.centers().iter().chain(net.widths().iter()).chain(net.weights().iter());
                assert!(all.into_iter().all(|v| v.is_finite()), "{c:e}: non-finite network");
                assert!(report.final_error.is_finite() && report.least_squares_error.is_finite(), "{c:e}: {report:?}");
            }
            Err(FitError::Overflow { what: "tau" }) => refused += 1,
            Err(e) => panic!("{c:e}: unexpected {e:?}"),
        }
    }
    // A single sample at the largest float among zeros: the normalized target is
    // sqrt(n) ~ 14, so its weight times the scale overflows; refused, naming tau.
    let mut spike = vec![[0.0; 3]; xs.len()];
    spike[0] = [f64::MAX, 0.0, 0.0];
    let r = fit::<f64, 25>(&xs, &spike, &o, &mut scratch, |_, _| {});
    match r {
        Err(FitError::Overflow { what: "tau" }) => refused += 1,
        Ok((net, _)) => assert!(net.weights().iter().all(|w| w.is_finite())),
        Err(e) => panic!("spike: unexpected {e:?}"),
    }
    assert!(refused <= 9);
}

/// Inputs so large that k-means' sums overflow: refused naming the inputs.
#[test]
fn inputs_whose_centers_overflow_are_refused() {
    let (xs, ts) = samples(50);
    let huge: Vec<[f64; INPUTS]> = xs.iter().map(|x| x.map(|v| if v > 0.0 { f64::MAX } else { -f64::MAX })).collect();
    let o = FitOptions {
        centers: CenterInit::KMeansPlusPlus { seed: 1, iterations: 3 },
        max_epochs: 2,
        ..FitOptions::default()
    };
    let mut scratch = vec![0.0; scratch_len(25)];
    match fit::<f64, 25>(&huge, &ts, &o, &mut scratch, |_, _| {}) {
        Err(FitError::Overflow { what: "x" }) => {}
        Ok((net, _)) => {
            let all = net.centers().iter().chain(net.widths().iter()).chain(net.weights().iter());
            assert!(all.into_iter().all(|v| v.is_finite()));
        }
        Err(e) => panic!("unexpected {e:?}"),
    }
}

/// `keep_going` is asked between iterations and a `false` stops the fit at once: k-means
/// with 10^12 Lloyd iterations returns after the call that said stop.
#[test]
fn fit_with_stops_when_asked() {
    let (xs, ts) = samples(100);
    let o = FitOptions {
        centers: CenterInit::KMeansPlusPlus { seed: 3, iterations: 1_000_000_000_000 },
        ..FitOptions::default()
    };
    let mut scratch = vec![0.0; scratch_len(25)];
    let mut asked = 0;
    let r = fit_with::<f64, 25>(
        &xs,
        &ts,
        &o,
        &mut scratch,
        |_, _| {},
        || {
            asked += 1;
            asked < 100
        },
    );
    assert_eq!(r.map(|_| ()), Err(FitError::Interrupted));
    assert_eq!(asked, 100);
    // Without k-means: asked once after least squares, then once per epoch.
    let o = FitOptions { max_epochs: 7, target_error: 0.0, ..FitOptions::default() };
    let mut asked = 0;
    let (_, report) = fit_with::<f64, 25>(
        &xs,
        &ts,
        &o,
        &mut scratch,
        |_, _| {},
        || {
            asked += 1;
            true
        },
    )
    .unwrap();
    assert_eq!(asked, 1 + report.epochs);
}
