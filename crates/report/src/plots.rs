//! The report's figures, each as PNG and SVG: learning curves per task with a ±1 std band
//! per method (Fig. 3), success against β (Fig. 5), and the ablation bars (Fig. 6).
//!
//! Text is drawn with DejaVu Sans, embedded, so a figure looks the same on every machine.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use pigoal_experiment::statistics::mean_and_std;

use crate::results::RunResult;

/// Okabe–Ito colours, distinguishable with every common colour-vision deficiency.
const PALETTE: [RGBColor; 8] = [
    RGBColor(213, 94, 0),
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(204, 121, 167),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
];

/// The colour of the `index`-th method of a report (the same in every figure).
pub fn colour(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

/// Registers the embedded font once per process.
pub(crate) fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

pub(crate) type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that cannot be drawn or written: the file, with plotters' or the image encoder's
/// error as its source.
#[derive(Debug, thiserror::Error)]
#[error("cannot {action} {}", path.display())]
pub(crate) struct Unplotted {
    action: &'static str,
    path: PathBuf,
    source: Box<dyn std::error::Error + Send + Sync>,
}

impl Unplotted {
    /// As an I/O error, which the figures' callers return.
    pub(crate) fn io(
        action: &'static str,
        path: &Path,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> std::io::Error {
        std::io::Error::other(Unplotted { action, path: path.to_path_buf(), source: Box::new(source) })
    }
}

/// Draws a figure twice, into `STEM.png` and `STEM.svg`; returns the two paths.
macro_rules! png_and_svg {
    ($stem:expr, $size:expr, $draw:expr) => {{
        register_font();
        let (stem, size): (&Path, (u32, u32)) = ($stem, $size);
        let (png, svg) = (stem.with_extension("png"), stem.with_extension("svg"));
        let mut pixels = vec![0u8; (size.0 * size.1 * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
            $draw(&root).map_err(|e| $crate::plots::Unplotted::io("draw", &png, e))?;
            root.present().map_err(|e| $crate::plots::Unplotted::io("draw", &png, e))?;
        }
        image::RgbImage::from_raw(size.0, size.1, pixels)
            .expect("the buffer is the image's size")
            .save(&png)
            .map_err(|e| $crate::plots::Unplotted::io("write", &png, e))?;
        {
            let root = SVGBackend::new(&svg, size).into_drawing_area();
            $draw(&root).map_err(|e| $crate::plots::Unplotted::io("draw", &svg, e))?;
            root.present().map_err(|e| $crate::plots::Unplotted::io("write", &svg, e))?;
        }
        Ok::<(PathBuf, PathBuf), std::io::Error>((png, svg))
    }};
}
pub(crate) use png_and_svg;

/// One method's curve: steps with the mean and std over the runs evaluated there.
pub struct MeanCurve {
    pub label: String,
    pub colour: RGBColor,
    pub points: Vec<(f64, f64, f64)>,
}

/// Mean and std over `runs` at every step any of them was evaluated.
pub fn mean_curve(label: String, colour: RGBColor, runs: &[&RunResult]) -> MeanCurve {
    let mut steps: Vec<usize> = runs.iter().flat_map(|r| r.curve.iter().map(|(s, _)| *s)).collect();
    steps.sort_unstable();
    steps.dedup();
    let points = steps
        .into_iter()
        .map(|step| {
            let values: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.curve.iter().find(|(s, _)| *s == step).map(|(_, v)| *v))
                .collect();
            let (mean, std) = mean_and_std(&values);
            (step as f64, mean, std)
        })
        .collect();
    MeanCurve { label, colour, points }
}

/// Fig. 3: success against environment steps, one line and ±1 std band per method.
pub fn learning_curves(
    stem: &Path,
    title: &str,
    y_label: &str,
    curves: &[MeanCurve],
) -> std::io::Result<(PathBuf, PathBuf)> {
    png_and_svg!(stem, (800, 520), |root: &DrawingArea<_, Shift>| draw_curves(root, title, y_label, curves))
}

fn draw_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    curves: &[MeanCurve],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let max_step = curves.iter().flat_map(|c| c.points.iter().map(|p| p.0)).fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..max_step, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .x_label_formatter(&|x| format_steps(*x))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    // Every band first, so that no band covers another method's line.
    for curve in curves {
        let band: Vec<(f64, f64)> = curve
            .points
            .iter()
            .map(|&(x, m, s)| (x, (m + s).min(1.0)))
            .chain(curve.points.iter().rev().map(|&(x, m, s)| (x, (m - s).max(0.0))))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(band, curve.colour.mix(0.15).filled())))?;
    }
    for curve in curves {
        chart
            .draw_series(LineSeries::new(
                curve.points.iter().map(|&(x, m, _)| (x, m)),
                curve.colour.stroke_width(2),
            ))?
            .label(curve.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], curve.colour.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(200, 200, 200))
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// One labelled value with its spread, for the bar and β figures.
pub struct Bar {
    pub label: String,
    pub colour: RGBColor,
    pub mean: f64,
    pub std: f64,
    pub runs: usize,
}

/// Fig. 5 and Fig. 6: a bar per label with a ±1 std whisker.
pub fn bars(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    bars: &[Bar],
) -> std::io::Result<(PathBuf, PathBuf)> {
    let width = (140 + 110 * bars.len() as u32).max(520);
    png_and_svg!(stem, (width, 480), |root: &DrawingArea<_, Shift>| draw_bars(
        root, title, x_label, y_label, bars
    ))
}

fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    bars: &[Bar],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    // Bar i is centred on x = i.
    let n = bars.len();
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(56)
        // Headroom above a success rate of 1 for the label over a bar's whisker, which would
        // otherwise run into the caption; the axis is labelled only up to 1.
        .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..1.1)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n.max(2) * 2 + 1)
        .y_label_formatter(&|y| if *y <= 1.0 + 1e-9 { format!("{y:.1}") } else { String::new() })
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .x_label_formatter(&|x| {
            let i = x.round();
            match bars.get(i as usize) {
                Some(bar) if (x - i).abs() < 1e-6 && i >= 0.0 => bar.label.clone(),
                _ => String::new(),
            }
        })
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (i, bar) in bars.iter().enumerate() {
        let x = i as f64;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - 0.35, 0.0), (x + 0.35, bar.mean)],
            bar.colour.mix(0.8).filled(),
        )))?;
        let (low, high) = ((bar.mean - bar.std).max(0.0), (bar.mean + bar.std).min(1.0));
        let whisker = [
            vec![(x, low), (x, high)],
            vec![(x - 0.08, low), (x + 0.08, low)],
            vec![(x - 0.08, high), (x + 0.08, high)],
        ];
        chart.draw_series(whisker.into_iter().map(|line| PathElement::new(line, BLACK.stroke_width(2))))?;
        chart.draw_series(std::iter::once(Text::new(
            format!("{:.2} (n={})", bar.mean, bar.runs),
            (x, high + 0.03),
            ("sans-serif", 13).into_font().color(&BLACK).pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Bottom,
            )),
        )))?;
    }
    Ok(())
}

/// 1500 → "1.5k", 2000000 → "2M".
fn format_steps(x: f64) -> String {
    let trim = |v: f64| format!("{v:.1}").trim_end_matches(".0").to_string();
    if x >= 1e6 {
        format!("{}M", trim(x / 1e6))
    } else if x >= 1e3 {
        format!("{}k", trim(x / 1e3))
    } else {
        format!("{x:.0}")
    }
}
