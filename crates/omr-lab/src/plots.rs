//! PNG plots of a run in the style of the paper's figures, from the run's recorded
//! [`Series`](omr_sim::Series):
//!
//! | file | what |
//! |---|---|
//! | `path.png` | the path, desired versus actual (the paper's fig. 4a) |
//! | `errors.png` | position errors `e_x`, `e_y`, `‖e_xy‖` and the heading error over time (figs. 4b and 5) |
//! | `wrench.png` | each wrench component with its terms: network, feedback, robust, PD (and the model feed-forward of `ct`) |
//! | `network.png` | `‖W‖_F` and the awake neurons over time |
//!
//! Text is drawn by plotters' pure-Rust `ab_glyph` path with DejaVu Sans Mono embedded in
//! the binary (`fonts/`, Bitstream Vera licence), so the plots need no system fonts.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;

use omr_sim::runner::{Run, RunError};

/// The embedded font.
static FONT: &[u8] = include_bytes!("../fonts/DejaVuSansMono.ttf");
/// The family name the plots ask for.
const FAMILY: &str = "sans-serif";

/// Plot size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlotOptions {
    /// Width of each PNG, px (default 1000; 200 to 8000).
    pub width: u32,
    /// Height of each PNG, px (default 700; 200 to 8000).
    pub height: u32,
}

impl Default for PlotOptions {
    fn default() -> Self {
        Self { width: 1000, height: 700 }
    }
}

/// The files [`write_plots`] writes, in order.
pub const PLOTS: [&str; 4] = ["path.png", "errors.png", "wrench.png", "network.png"];

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is a fixed, valid TTF: a failure here is a build defect, caught by the tests.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Writes the [`PLOTS`] of `run` into `dir` (which must exist) and returns their paths.
/// A run without a recorded series (sample rate 0) is refused.
pub fn write_plots(run: &Run, dir: &Path, opts: &PlotOptions) -> Result<Vec<PathBuf>, RunError> {
    let mut out = Vec::new();
    for name in PLOTS {
        let file = dir.join(name);
        write_plot(run, name, &file, opts)?;
        out.push(file);
    }
    Ok(out)
}

/// Writes one of the [`PLOTS`] (`name`, e.g. `"errors.png"`) of `run` to `file`, for pages
/// that want a figure under a name of their own (`omr-sim report`). Refused like
/// [`write_plots`], and for a name that is not one of the [`PLOTS`].
pub fn write_plot(run: &Run, name: &str, file: &Path, opts: &PlotOptions) -> Result<(), RunError> {
    for (field, v) in [("width", opts.width), ("height", opts.height)] {
        if !(200..=8000).contains(&v) {
            return Err(RunError::output(file, format!("plot {field} {v} px is outside 200 to 8000")));
        }
    }
    if run.series.t.len() < 2 {
        return Err(RunError::output(file, "the run recorded fewer than 2 samples (sample rate 0?): nothing to plot"));
    }
    let draw = match name {
        "path.png" => path as Painter,
        "errors.png" => errors as Painter,
        "wrench.png" => wrench as Painter,
        "network.png" => network as Painter,
        _ => return Err(RunError::output(file, format!("`{name}` is not one of the plots {PLOTS:?}"))),
    };
    register_font();
    // Drawn in memory, encoded as PNG here, and written by the rule of `omr_sim::output`
    // (atomically; through a link; a FIFO or directory refused).
    let mut rgb = vec![0u8; opts.width as usize * opts.height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (opts.width, opts.height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| RunError::output(file, e))?;
        draw(run, &root).map_err(|e| RunError::output(file, e))?;
        root.present().map_err(|e| RunError::output(file, e))?;
    }
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &rgb,
        opts.width,
        opts.height,
        image::ColorType::Rgb8,
    )
    .map_err(|e| RunError::output(file, e))?;
    omr_sim::output::write(file, "--out", &png)?;
    Ok(())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Painter = for<'a, 'b> fn(&'b Run, &'b Area<'a>) -> Result<(), Box<dyn std::error::Error + 'static>>;
type Res = Result<(), Box<dyn std::error::Error + 'static>>;

const DESIRED: RGBColor = RGBColor(200, 30, 30);
const ACTUAL: RGBColor = RGBColor(20, 80, 200);
const COLORS: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(20, 80, 200),
    RGBColor(200, 30, 30),
    RGBColor(30, 150, 60),
    RGBColor(230, 140, 0),
    RGBColor(140, 60, 170),
];

/// `[lo, hi]` of the finite values, padded by 5 % (and widened when flat).
fn range<I: IntoIterator<Item = f64>>(values: I) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 1e-12 * (1.0 + lo.abs().max(hi.abs())) { 0.05 * span } else { 0.5 * (1.0 + lo.abs()) * 1e-3 };
    (lo - pad, hi + pad)
}

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Axes, labels and the bold grid only (the fine grid made the PNGs three times larger).
fn mesh(chart: &mut Chart<'_, '_>, x_desc: &str, y_desc: &str) -> Res {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FAMILY, 13))
        .light_line_style(WHITE)
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    Ok(())
}

/// The series' legend, upper right.
fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> Res {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 13))
        .draw()?;
    Ok(())
}

fn caption(run: &Run, what: &str) -> String {
    format!("{what}: {} / {} / seed {}", run.scenario, run.controller, run.seed)
}

/// Draws `lines` (label, color, values) against `t` in `area`.
fn panel(area: &Area<'_>, title: &str, t: &[f64], y_desc: &str, lines: &[(&str, RGBColor, Vec<f64>)]) -> Res {
    let t_end = t.last().copied().unwrap_or(1.0).max(1e-9);
    let (lo, hi) = range(lines.iter().flat_map(|(_, _, v)| v.iter().copied()));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FAMILY, 18))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    mesh(&mut chart, "t [s]", y_desc)?;
    for (label, color, v) in lines {
        let c = *color;
        chart
            .draw_series(LineSeries::new(t.iter().copied().zip(v.iter().copied()).filter(|p| p.1.is_finite()), c))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
    }
    legend(&mut chart)
}

fn path(run: &Run, root: &Area<'_>) -> Res {
    let s = &run.series;
    let xs = s.q.iter().chain(&s.q_d).map(|q| q[0]);
    let ys = s.q.iter().chain(&s.q_d).map(|q| q[1]);
    let (mut x0, mut x1) = range(xs);
    let (mut y0, mut y1) = range(ys);
    // Equal scales on both axes (the plot area is roughly the image less the labels).
    let (w, h) = root.dim_in_pixel();
    let (pw, ph) = ((w as f64 - 100.0).max(1.0), (h as f64 - 90.0).max(1.0));
    let per_px = ((x1 - x0) / pw).max((y1 - y0) / ph);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    (x0, x1) = (cx - 0.5 * per_px * pw, cx + 0.5 * per_px * pw);
    (y0, y1) = (cy - 0.5 * per_px * ph, cy + 0.5 * per_px * ph);
    let mut chart = ChartBuilder::on(root)
        .caption(caption(run, "path"), (FAMILY, 20))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    mesh(&mut chart, "x [m]", "y [m]")?;
    chart
        .draw_series(LineSeries::new(s.q_d.iter().map(|q| (q[0], q[1])), DESIRED.stroke_width(2)))?
        .label("desired q_d")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], DESIRED));
    chart
        .draw_series(LineSeries::new(s.q.iter().map(|q| (q[0], q[1])), ACTUAL))?
        .label("actual q")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ACTUAL));
    if let (Some(a), Some(d)) = (s.q.first(), s.q_d.first()) {
        chart.draw_series([
            Circle::new((a[0], a[1]), 4, ACTUAL.filled()),
            Circle::new((d[0], d[1]), 4, DESIRED.filled()),
        ])?;
    }
    legend(&mut chart)
}

fn errors(run: &Run, root: &Area<'_>) -> Res {
    let s = &run.series;
    let e: Vec<[f64; 3]> =
        s.q.iter().zip(&s.q_d).map(|(q, d)| [d[0] - q[0], d[1] - q[1], omr_core::wrap_angle(d[2] - q[2])]).collect();
    let mm = |k: usize| e.iter().map(|e| 1e3 * e[k]).collect::<Vec<_>>();
    let norm = e.iter().map(|e| 1e3 * e[0].hypot(e[1])).collect::<Vec<_>>();
    let areas = root.split_evenly((2, 1));
    panel(
        &areas[0],
        &caption(run, "position error"),
        &s.t,
        "[mm]",
        &[("e_x", COLORS[1], mm(0)), ("e_y", COLORS[2], mm(1)), ("|e_xy|", COLORS[0], norm)],
    )?;
    panel(&areas[1], "heading error", &s.t, "[mrad]", &[("e_phi", COLORS[3], mm(2))])
}

fn wrench(run: &Run, root: &Area<'_>) -> Res {
    let s = &run.series;
    let areas = root.split_evenly((3, 1));
    let names = ["F_x [N]", "F_y [N]", "M_z [N m]"];
    for (k, area) in areas.iter().enumerate() {
        let pick = |f: &dyn Fn(&omr_sim::Terms) -> [f64; 3]| s.terms.iter().map(|t| f(t)[k]).collect::<Vec<_>>();
        let mut lines = vec![
            ("tau", COLORS[0], s.tau.iter().map(|t| t[k]).collect::<Vec<_>>()),
            ("network", COLORS[1], pick(&|t| t.network)),
            ("feedback", COLORS[2], pick(&|t| t.feedback)),
            ("robust", COLORS[3], pick(&|t| t.robust)),
            ("PD", COLORS[4], pick(&|t| t.pd)),
        ];
        let model = pick(&|t| t.model);
        if model.iter().any(|m| *m != 0.0) {
            lines.push(("model", COLORS[5], model));
        }
        let title = if k == 0 { caption(run, "wrench and its terms") } else { String::new() };
        panel(area, &title, &s.t, names[k], &lines)?;
    }
    Ok(())
}

fn network(run: &Run, root: &Area<'_>) -> Res {
    let s = &run.series;
    let areas = root.split_evenly((2, 1));
    panel(&areas[0], &caption(run, "weight norm"), &s.t, "||W||_F", &[("||W||_F", COLORS[1], s.w_norm.clone())])?;
    let awake = s.terms.iter().map(|t| t.awake as f64).collect::<Vec<_>>();
    panel(&areas[1], "awake neurons", &s.t, "neurons", &[("awake", COLORS[3], awake)])
}
