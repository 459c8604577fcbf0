//! Time-response plots of a trajectory (states and controls against time),
//! as SVG (plotters).

use std::path::Path;

use anyhow::{Result, bail};
use nonholonomic::sim::Trajectory;
use plotters::prelude::*;

/// What to draw.
pub struct PlotSpec<'a> {
    /// Title line (model, task, status).
    pub title: String,
    /// State names.
    pub states: &'a [String],
    /// Input names.
    pub inputs: &'a [String],
    /// Goal state, drawn as dashed levels at t = T.
    pub goal: Option<&'a [f64]>,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Width and height of the plots in pixels.
pub const SIZE: (u32, u32) = (1000, 700);

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

/// The embedded font (DejaVu Sans, see `assets/DejaVuSans-LICENSE.txt`), so
/// that PNG and GIF output needs no system fonts.
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Register the embedded font as "sans-serif" (once).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The embedded file is a valid TrueType font; a failure would only
        // lose the text, so it is not fatal.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Output formats by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Scalable vector graphics.
    Svg,
    /// Portable network graphics.
    Png,
    /// Animated GIF (animations only).
    Gif,
}

/// The format named by `path`'s extension, among `allowed`.
pub fn format(path: &Path, allowed: &[Format]) -> Result<Format> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let found = match ext.as_deref() {
        Some("svg") => Some(Format::Svg),
        Some("png") => Some(Format::Png),
        Some("gif") => Some(Format::Gif),
        _ => None,
    };
    match found {
        Some(f) if allowed.contains(&f) => Ok(f),
        _ => {
            let names: Vec<&str> = allowed
                .iter()
                .map(|f| match f {
                    Format::Svg => ".svg",
                    Format::Png => ".png",
                    Format::Gif => ".gif",
                })
                .collect();
            bail!(
                "cannot write '{}': give a file name ending in {}",
                path.display(),
                names.join(" or ")
            )
        }
    }
}

/// Draw `traj` into `path` (.svg or .png).
pub fn write(path: &Path, traj: &Trajectory, spec: &PlotSpec<'_>) -> Result<()> {
    register_font();
    let err = |e: String| anyhow::anyhow!("cannot draw the plot '{}': {e}", path.display());
    if format(path, &[Format::Svg, Format::Png])? == Format::Svg {
        let root = SVGBackend::new(path, SIZE).into_drawing_area();
        draw(&root, traj, spec).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    } else {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        draw(&root, traj, spec).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(())
}

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    traj: &Trajectory,
    spec: &PlotSpec<'_>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(&spec.title, ("sans-serif", 22))?;
    let (top, bottom) = root.split_vertically(SIZE.1 * 55 / 100);
    let t_end = traj.t.last().copied().unwrap_or(1.0).max(f64::MIN_POSITIVE);
    let goal_values = spec.goal.unwrap_or(&[]).iter().copied();
    let (lo, hi) = bounds(traj.q.iter().flatten().copied().chain(goal_values));
    let mut chart = ChartBuilder::on(&top)
        .margin(10)
        .caption("states", ("sans-serif", 16))
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart.configure_mesh().x_desc("t [s]").draw()?;
    for (i, name) in spec.states.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                traj.t.iter().zip(&traj.q).map(|(t, q)| (*t, q[i])),
                color.stroke_width(2),
            ))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        if let Some(goal) = spec.goal {
            // The goal level over the last tenth of the horizon, dashed.
            let g = goal[i];
            let dashes = (0..5).map(|k| {
                let a = t_end * (0.9 + 0.02 * k as f64);
                PathElement::new(vec![(a, g), (a + 0.01 * t_end, g)], color.stroke_width(3))
            });
            chart.draw_series(dashes)?;
        }
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    let (lo, hi) = bounds(traj.u.iter().flatten().copied());
    let mut chart = ChartBuilder::on(&bottom)
        .margin(10)
        .caption("controls", ("sans-serif", 16))
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart.configure_mesh().x_desc("t [s]").draw()?;
    for (j, name) in spec.inputs.iter().enumerate() {
        let color = PALETTE[(j + 3) % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                traj.t.iter().zip(&traj.u).map(|(t, u)| (*t, u[j])),
                color.stroke_width(2),
            ))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    Ok(())
}

/// One panel of [`write_panels`]: a caption and named series over the
/// common time axis, each with an optional goal level (dashed at the end).
pub struct Panel {
    /// Caption (quantity and unit).
    pub caption: String,
    /// (name, values at the sample times, goal).
    pub series: Vec<(String, Vec<f64>, Option<f64>)>,
}

/// Stacked panels against time, each on its own scale (for quantities of
/// different sizes, e.g. attitude, position and velocities), into `path`
/// (.svg or .png).
pub fn write_panels(path: &Path, title: &str, t: &[f64], panels: &[Panel]) -> Result<()> {
    register_font();
    let err = |e: String| anyhow::anyhow!("cannot draw the plot '{}': {e}", path.display());
    let size = (SIZE.0, 230 * panels.len().max(1) as u32 + 40);
    if format(path, &[Format::Svg, Format::Png])? == Format::Svg {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_panels(&root, title, t, panels).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_panels(&root, title, t, panels).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(())
}

fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    t: &[f64],
    panels: &[Panel],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let t_end = t.last().copied().unwrap_or(1.0).max(f64::MIN_POSITIVE);
    for (area, panel) in root
        .split_evenly((panels.len().max(1), 1))
        .iter()
        .zip(panels)
    {
        let values = panel
            .series
            .iter()
            .flat_map(|(_, v, g)| v.iter().copied().chain(*g));
        let (lo, hi) = bounds(values);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .caption(&panel.caption, ("sans-serif", 16))
            .x_label_area_size(28)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_end, lo..hi)?;
        // Ticks at 0 come out as ±1e-17 noise: print them as 0.
        let span = hi - lo;
        let label = move |v: &f64| {
            if v.abs() < 1e-9 * span {
                "0".to_string()
            } else {
                format!("{v:.3e}")
            }
        };
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_label_formatter(&label)
            .draw()?;
        for (i, (name, v, goal)) in panel.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    t.iter().copied().zip(v.iter().copied()),
                    color.stroke_width(2),
                ))?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            if let Some(g) = *goal {
                let dashes = (0..5).map(|k| {
                    let a = t_end * (0.9 + 0.02 * k as f64);
                    PathElement::new(vec![(a, g), (a + 0.01 * t_end, g)], color.stroke_width(3))
                });
                chart.draw_series(dashes)?;
            }
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()?;
    }
    Ok(())
}

/// A heat map of log10(ratio) over a (coordinate, parameter) grid given as
/// (x, y, ratio) cells of an nx × ny grid; `mark_s` draws the singular set
/// S = {θ₂ = kπ} as vertical lines.
pub fn heat_map(
    path: &Path,
    title: &str,
    labels: (&str, &str),
    cells: &[(f64, f64, f64)],
    (nx, ny): (usize, usize),
    mark_s: bool,
) -> Result<()> {
    register_font();
    let err = |e: String| anyhow::anyhow!("cannot draw the map '{}': {e}", path.display());
    if format(path, &[Format::Svg, Format::Png])? == Format::Svg {
        let root = SVGBackend::new(path, SIZE).into_drawing_area();
        draw_heat(&root, title, labels, cells, (nx, ny), mark_s).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    } else {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        draw_heat(&root, title, labels, cells, (nx, ny), mark_s).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(())
}

fn draw_heat<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    labels: (&str, &str),
    cells: &[(f64, f64, f64)],
    (nx, ny): (usize, usize),
    mark_s: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (x0, x1) = bounds_exact(cells.iter().map(|c| c.0));
    let (y0, y1) = bounds_exact(cells.iter().map(|c| c.1));
    let (dx, dy) = (
        (x1 - x0) / (nx.max(2) - 1) as f64,
        (y1 - y0) / (ny.max(2) - 1) as f64,
    );
    let logs: Vec<f64> = cells.iter().map(|c| c.2.max(1e-17).log10()).collect();
    let (lo, hi) = bounds_exact(logs.iter().copied());
    let span = (hi - lo).max(1e-12);
    let mut chart = ChartBuilder::on(root)
        .margin(15)
        .caption(title, ("sans-serif", 18))
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(
            (x0 - dx / 2.0)..(x1 + dx / 2.0),
            (y0 - dy / 2.0)..(y1 + dy / 2.0),
        )?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .draw()?;
    chart.draw_series(cells.iter().zip(&logs).map(|(c, l)| {
        let v = (l - lo) / span;
        let color = HSLColor(0.66 * (1.0 - v), 0.85, 0.5);
        Rectangle::new(
            [
                (c.0 - dx / 2.0, c.1 - dy / 2.0),
                (c.0 + dx / 2.0, c.1 + dy / 2.0),
            ],
            color.filled(),
        )
    }))?;
    if mark_s {
        let k0 = (x0 / std::f64::consts::PI).ceil() as i64;
        let k1 = (x1 / std::f64::consts::PI).floor() as i64;
        for k in k0..=k1 {
            let x = k as f64 * std::f64::consts::PI;
            chart
                .draw_series(LineSeries::new(
                    [(x, y0 - dy / 2.0), (x, y1 + dy / 2.0)],
                    BLACK.stroke_width(3),
                ))?
                .label(if k == k0 { "S: sin θ2 = 0" } else { "" });
        }
    }
    root.draw(&Text::new(
        format!("blue: log10 ratio = {lo:.1}   red: {hi:.1}"),
        (60, (SIZE.1 - 22) as i32),
        ("sans-serif", 15),
    ))?;
    Ok(())
}

fn bounds_exact(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    }
}
