//! Learning-curve figures with plotters: the paper's two-panel figure per run and a comparison
//! of several runs, each drawn once into an SVG string and once into an RGB buffer saved as PNG
//! (text from the DejaVu Sans subset embedded in the binary, so no system font is needed).

use super::run::{across_mean_std, RunStats};
use super::ReportError;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::OnceLock;

/// DejaVu Sans, ASCII + a few symbols; see assets/fonts/README.md.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");

/// Registers the embedded font as plotters' "sans-serif" (once per process).
fn ensure_font() -> Result<(), ReportError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ReportError::Plot(
            "embedded font could not be parsed".into(),
        ))
    }
}

/// Size of the per-run figure (two panels side by side).
pub const RUN_SIZE: (u32, u32) = (1400, 560);
/// Size of the comparison figure.
pub const COMPARE_SIZE: (u32, u32) = (900, 600);

/// Colour of the kept agents' mean curve in the per-run figure.
pub const MEAN_COLOR: RGBColor = RGBColor(0x1f, 0x3a, 0x93);

/// Tableau-10 colours (distinct, colour-blind tolerant); curves cycle through them.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x8c, 0x56, 0x4b),
    RGBColor(0xe3, 0x77, 0xc2),
    RGBColor(0x7f, 0x7f, 0x7f),
    RGBColor(0xbc, 0xbd, 0x22),
    RGBColor(0x17, 0xbe, 0xcf),
];

/// Colour of the dashed "solved" line at the environment's reward threshold.
pub const SOLVED_COLOR: RGBColor = RGBColor(0x60, 0x60, 0x60);

/// Opacity of the ±σ bands.
const BAND_ALPHA: f64 = 0.18;

fn perr<E: std::fmt::Display>(e: E) -> ReportError {
    ReportError::Plot(e.to_string())
}

/// A band polygon: upper edge left to right, lower edge right to left.
fn band(mean: &[f64], sd: &[f64], lo: f64, hi: f64) -> Vec<(f64, f64)> {
    let clamp = |v: f64| v.clamp(lo, hi);
    let mut pts: Vec<(f64, f64)> = mean
        .iter()
        .zip(sd)
        .enumerate()
        .map(|(t, (m, s))| ((t + 1) as f64, clamp(m + s)))
        .collect();
    pts.extend(
        mean.iter()
            .zip(sd)
            .enumerate()
            .rev()
            .map(|(t, (m, s))| ((t + 1) as f64, clamp(m - s))),
    );
    pts
}

fn line(ys: &[f64]) -> Vec<(f64, f64)> {
    ys.iter()
        .enumerate()
        .map(|(t, &y)| ((t + 1) as f64, y))
        .collect()
}

/// y range: the curves' means and the threshold, widened by the ±σ bands at most 15% of the
/// means' span (bands beyond come from the spread, not from returns), plus a small margin.
fn y_range(curves: &[(&[f64], &[f64])], threshold: Option<f64>) -> (f64, f64) {
    let (mut mlo, mut mhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (m, _) in curves {
        for &a in m.iter().filter(|a| a.is_finite()) {
            mlo = mlo.min(a);
            mhi = mhi.max(a);
        }
    }
    if let Some(t) = threshold {
        mlo = mlo.min(t);
        mhi = mhi.max(t);
    }
    if !mlo.is_finite() {
        return (0.0, 1.0);
    }
    let span = (mhi - mlo).max(1.0);
    let (mut lo, mut hi) = (mlo, mhi);
    for (m, s) in curves {
        for (a, b) in m.iter().zip(s.iter()) {
            if a.is_finite() && b.is_finite() {
                lo = lo.min(a - b);
                hi = hi.max(a + b);
            }
        }
    }
    let lo = lo.max(mlo - 0.15 * span);
    let hi = hi.min(mhi + 0.15 * span);
    (lo - 0.025 * span, hi + 0.025 * span)
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The environment's reward threshold (gymnasium's "solved" level, e.g. 195 for CartPole-v0)
/// as a dashed reference line; none when the environment has no threshold.
fn draw_solved<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    n: f64,
    threshold: Option<f64>,
    legend: bool,
) -> Result<(), ReportError> {
    let Some(t) = threshold else {
        return Ok(());
    };
    let series = chart
        .draw_series(DashedLineSeries::new(
            vec![(1.0, t), (n, t)],
            6,
            4,
            SOLVED_COLOR.stroke_width(1),
        ))
        .map_err(perr)?;
    if legend {
        series
            .label(format!("{t} (solved)"))
            .legend(|(x, y)| Rectangle::new([(x, y), (x + 20, y + 1)], SOLVED_COLOR.filled()));
    }
    Ok(())
}

/// A panel over episodes `1..n` and returns `lo..hi`, with the shared axes and mesh style.
#[allow(clippy::too_many_arguments)]
fn episode_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: String,
    caption_size: u32,
    margin: u32,
    y_desc: String,
    n: f64,
    lo: f64,
    hi: f64,
) -> Result<Chart<'a, DB>, ReportError> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", caption_size))
        .margin(margin)
        .margin_right(28)
        .x_label_area_size(45)
        .y_label_area_size(62)
        .build_cartesian_2d(1f64..n, lo..hi)
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc("episode")
        .y_desc(y_desc)
        // At most one label per episode: with fewer than ten episodes plotters' default of ten
        // labels would print fractional episodes rounded to repeated integers.
        .x_labels((n as usize).clamp(2, 10))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(WHITE)
        .draw()
        .map_err(perr)?;
    Ok(chart)
}

fn draw_run<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    stats: &RunStats,
) -> Result<(), ReportError> {
    root.fill(&WHITE).map_err(perr)?;
    let n = stats.mean.len().max(2) as f64;
    let title = format!(
        "{}: {} of {} agents kept",
        stats.label,
        stats.kept.len(),
        stats.kept.len() + stats.dropped.len()
    );
    let root = root.titled(&title, ("sans-serif", 24)).map_err(perr)?;
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);

    // Left: mean of the kept agents' raw returns, ±1σ across agents.
    let (lo, hi) = y_range(&[(&stats.mean, &stats.std)], stats.threshold);
    let mut chart = episode_chart(
        &left,
        "Mean return of kept agents ± 1σ".into(),
        18,
        12,
        "return".into(),
        n,
        lo,
        hi,
    )?;
    if !stats.kept.is_empty() {
        chart
            .draw_series(std::iter::once(Polygon::new(
                band(&stats.mean, &stats.std, lo, hi),
                MEAN_COLOR.mix(BAND_ALPHA).filled(),
            )))
            .map_err(perr)?
            .label("± 1σ across agents")
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 5), (x + 20, y + 5)],
                    MEAN_COLOR.mix(BAND_ALPHA).filled(),
                )
            });
        chart
            .draw_series(LineSeries::new(
                line(&stats.mean),
                MEAN_COLOR.stroke_width(2),
            ))
            .map_err(perr)?
            .label(format!("mean over {} agents", stats.kept.len()))
            .legend(|(x, y)| Rectangle::new([(x, y - 1), (x + 20, y + 1)], MEAN_COLOR.filled()));
        draw_solved(&mut chart, n, stats.threshold, true)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(perr)?;
    }

    // Right: each kept agent's moving average with its moving ±σ.
    let curves: Vec<(&[f64], &[f64])> = stats
        .agent_ma
        .iter()
        .map(|(m, s)| (m.as_slice(), s.as_slice()))
        .collect();
    let (lo, hi) = y_range(&curves, stats.threshold);
    let mut chart = episode_chart(
        &right,
        format!("Moving average (window {}) per agent ± σ", stats.window),
        18,
        12,
        format!("return, MA{}", stats.window),
        n,
        lo,
        hi,
    )?;
    for (k, (m, s)) in curves.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(std::iter::once(Polygon::new(
                band(m, s, lo, hi),
                c.mix(BAND_ALPHA * 0.6).filled(),
            )))
            .map_err(perr)?;
    }
    for (k, (m, _)) in curves.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(line(m), c.stroke_width(1)))
            .map_err(perr)?;
    }
    draw_solved(&mut chart, n, stats.threshold, false)?;
    root.present().map_err(perr)?;
    Ok(())
}

fn draw_compare<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[RunStats],
) -> Result<(), ReportError> {
    root.fill(&WHITE).map_err(perr)?;
    let window = runs.first().map_or(20, |r| r.window);
    // Per run: mean over kept agents of their MA, ±σ across agents of the MA.
    let series: Vec<(String, Vec<f64>, Vec<f64>)> = runs
        .iter()
        .map(|r| {
            let mas: Vec<&[f64]> = r.agent_ma.iter().map(|(m, _)| m.as_slice()).collect();
            let (m, s) = across_mean_std(&mas);
            let label = format!(
                "{} ({} of {} agents)",
                r.label,
                r.kept.len(),
                r.kept.len() + r.dropped.len()
            );
            (label, m, s)
        })
        .collect();
    let n = series.iter().map(|s| s.1.len()).max().unwrap_or(2).max(2) as f64;
    let refs: Vec<(&[f64], &[f64])> = series
        .iter()
        .map(|(_, m, s)| (m.as_slice(), s.as_slice()))
        .collect();
    // One dashed line when every run shares its threshold (runs of different environments
    // have no common "solved" level).
    let threshold = runs
        .first()
        .and_then(|r| r.threshold)
        .filter(|t| runs.iter().all(|r| r.threshold == Some(*t)));
    let (lo, hi) = y_range(&refs, threshold);
    let mut chart = episode_chart(
        root,
        format!("Comparison: mean MA{window} of kept agents ± 1σ"),
        22,
        14,
        format!("return, MA{window}"),
        n,
        lo,
        hi,
    )?;
    for (k, (_, m, s)) in series.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(std::iter::once(Polygon::new(
                band(m, s, lo, hi),
                c.mix(BAND_ALPHA).filled(),
            )))
            .map_err(perr)?;
    }
    for (k, (label, m, _)) in series.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(line(m), c.stroke_width(2)))
            .map_err(perr)?
            .label(label.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 2), (x + 20, y + 2)], c.filled()));
    }
    draw_solved(&mut chart, n, threshold, true)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(perr)?;
    root.present().map_err(perr)?;
    Ok(())
}

/// A figure rendered both ways.
pub struct Figure {
    pub svg: String,
    pub png: Vec<u8>,
    pub size: (u32, u32),
}

fn render(
    size: (u32, u32),
    draw_svg: impl Fn(&DrawingArea<SVGBackend, Shift>) -> Result<(), ReportError>,
    draw_bmp: impl Fn(&DrawingArea<BitMapBackend, Shift>) -> Result<(), ReportError>,
) -> Result<Figure, ReportError> {
    ensure_font()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_svg(&root)?;
    }
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw_bmp(&root)?;
    }
    Ok(Figure {
        svg,
        png: encode_png(&rgb, size)?,
        size,
    })
}

/// Encodes an 8-bit RGB buffer as PNG.
pub fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, ReportError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut writer = enc.write_header().map_err(perr)?;
        writer.write_image_data(rgb).map_err(perr)?;
    }
    Ok(out)
}

/// The paper's figure for one run.
pub fn run_figure(stats: &RunStats) -> Result<Figure, ReportError> {
    render(RUN_SIZE, |r| draw_run(r, stats), |r| draw_run(r, stats))
}

/// Several runs on one plot.
pub fn compare_figure(runs: &[RunStats]) -> Result<Figure, ReportError> {
    render(
        COMPARE_SIZE,
        |r| draw_compare(r, runs),
        |r| draw_compare(r, runs),
    )
}
