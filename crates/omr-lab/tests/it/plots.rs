//! The plots: four PNGs of the requested size that decode, with the drawn lines in them;
//! refusals for a run without samples and for bad sizes.

use crate::common;

use omr_lab::plots::{PLOTS, PlotOptions, write_plots};
use omr_sim::{RunOptions, Scenario, run};

#[test]
fn the_four_plots_are_non_trivial_pngs() {
    let dir = common::scratch("plots");
    let sc = Scenario::builtin("paper-fig4").unwrap();
    let r = run(&sc, "rbf", &RunOptions { duration: Some(2.0), ..RunOptions::default() }).unwrap();
    let opts = PlotOptions { width: 640, height: 480 };
    let files = write_plots(&r, &dir, &opts).unwrap();
    assert_eq!(files.len(), PLOTS.len());
    for (f, name) in files.iter().zip(PLOTS) {
        assert_eq!(f.file_name().unwrap(), name);
        let img = image::open(f).unwrap_or_else(|e| panic!("{}: {e}", f.display())).to_rgb8();
        assert_eq!(img.dimensions(), (640, 480), "{name}");
        let mut colors = std::collections::HashSet::new();
        let mut ink = 0usize;
        for p in img.pixels() {
            colors.insert(p.0);
            ink += (p.0 != [255, 255, 255]) as usize;
        }
        let frac = ink as f64 / (640.0 * 480.0);
        // Axes, text (anti-aliased: many shades) and lines, on a mostly white page.
        assert!(colors.len() > 20, "{name}: {} colours", colors.len());
        assert!(frac > 0.01 && frac < 0.6, "{name}: {frac} of the pixels drawn");
        // Text is drawn (the embedded font): anti-aliased grey shades exist.
        assert!(colors.iter().any(|c| c[0] == c[1] && c[1] == c[2] && c[0] > 30 && c[0] < 220), "{name}: no text");
    }
    // The path plot holds both curves' colours (desired red, actual blue).
    let img = image::open(&files[0]).unwrap().to_rgb8();
    let count = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
    assert!(count([200, 30, 30]) > 50, "desired path not drawn");
    assert!(count([20, 80, 200]) > 50, "actual path not drawn");
}

#[test]
fn runs_without_samples_and_bad_sizes_are_refused() {
    let dir = common::scratch("plots-bad");
    let sc = Scenario::builtin("circle").unwrap();
    let r = run(&sc, "pd", &RunOptions { duration: Some(0.2), sample_rate: 0.0, ..RunOptions::default() }).unwrap();
    let err = write_plots(&r, &dir, &PlotOptions::default()).unwrap_err();
    assert!(err.to_string().contains("samples"), "{err}");
    let r = run(&sc, "pd", &RunOptions { duration: Some(0.2), ..RunOptions::default() }).unwrap();
    for (o, what) in
        [(PlotOptions { width: 10, height: 480 }, "width"), (PlotOptions { width: 640, height: 9000 }, "height")]
    {
        let err = write_plots(&r, &dir, &o).unwrap_err();
        assert!(err.to_string().contains(what), "{err}");
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing written on refusal");
}
