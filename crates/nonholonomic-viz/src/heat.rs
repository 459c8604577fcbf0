//! Heat maps over a grid (the σ-map of the Gramian), coloured with viridis,
//! with a colour bar and its labelled scale right of the map.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::colormap::viridis;
use crate::ticks::{plain_label, ticks};
use crate::{DESC_FONT, DrawResult, Format, LABEL_FONT, VizError, draw_error, font, format_of};

/// Size of the heat maps \[px\].
pub const HEAT_SIZE: (u32, u32) = (1000, 700);
/// Width of the colour-bar strip right of the map [px].
const BAR_STRIP: u32 = 150;
/// Height of the note line under the map [px].
const FOOTER: u32 = 30;

/// Vertical lines at every integer multiple of `period` inside the map's
/// horizontal range (e.g. a singular set θ₂ = kπ), with a key text.
#[derive(Debug, Clone, PartialEq)]
pub struct VerticalLines {
    /// The spacing of the lines (> 0).
    pub period: f64,
    /// What they mark (shown under the map).
    pub label: String,
}

/// A heat map of values on an nx × ny grid.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatMap<'a> {
    /// The title.
    pub title: String,
    /// Horizontal axis label, with its unit.
    pub x_label: String,
    /// Vertical axis label, with its unit.
    pub y_label: String,
    /// The colour bar's label (the quantity shown, e.g. "log10 λmin/λmax").
    pub value_label: String,
    /// (x, y, value) of every cell.
    pub cells: &'a [(f64, f64, f64)],
    /// Cells along x and along y.
    pub grid: (usize, usize),
    /// Colour by log10 of the values (values ≤ 1e-17 count as 1e-17).
    pub log10: bool,
    /// Lines to mark, if any.
    pub lines: Option<VerticalLines>,
}

fn bounds_exact(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    }
}

/// Draw `map` into `path` (.svg or .png).
pub fn write_heat_map(path: &Path, map: &HeatMap<'_>) -> Result<(), VizError> {
    let fmt = format_of(path, &[Format::Svg, Format::Png])?;
    if map.cells.is_empty() {
        return Err(VizError::BadInput("the map has no cells".into()));
    }
    if let Some(l) = &map.lines
        && !(l.period.is_finite() && l.period > 0.0)
    {
        return Err(VizError::BadInput(format!(
            "the line spacing {} is not a positive number",
            l.period
        )));
    }
    font::register();
    let err = draw_error(path);
    if fmt == Format::Svg {
        let root = SVGBackend::new(path, HEAT_SIZE).into_drawing_area();
        draw_heat(&root, map).map_err(&err)?;
        root.present().map_err(|e| err(e.into()))?;
    } else {
        let root = BitMapBackend::new(path, HEAT_SIZE).into_drawing_area();
        draw_heat(&root, map).map_err(&err)?;
        root.present().map_err(|e| err(e.into()))?;
    }
    Ok(())
}

fn draw_heat<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, map: &HeatMap<'_>) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (nx, ny) = map.grid;
    let cells = map.cells;
    let (x0, x1) = bounds_exact(cells.iter().map(|c| c.0));
    let (y0, y1) = bounds_exact(cells.iter().map(|c| c.1));
    let cell = |lo: f64, hi: f64, n: usize| {
        let d = (hi - lo) / (n.max(2) - 1) as f64;
        if d > 0.0 { d } else { 1.0 }
    };
    let (dx, dy) = (cell(x0, x1, nx), cell(y0, y1, ny));
    let values: Vec<f64> = cells
        .iter()
        .map(|c| {
            if map.log10 {
                c.2.max(1e-17).log10()
            } else {
                c.2
            }
        })
        .collect();
    let (lo, hi) = bounds_exact(values.iter().copied());
    let span = (hi - lo).max(1e-12);
    let root = root.titled(&map.title, ("sans-serif", 18))?;
    let (body, footer) = root.split_vertically(root.dim_in_pixel().1.saturating_sub(FOOTER));
    let (w, _) = body.dim_in_pixel();
    let (main, bar) = body.split_horizontally(w.saturating_sub(BAR_STRIP));
    let (xr, yr) = (
        (x0 - dx / 2.0)..(x1 + dx / 2.0),
        (y0 - dy / 2.0)..(y1 + dy / 2.0),
    );
    let (xspan, yspan) = (xr.end - xr.start, yr.end - yr.start);
    let mut chart = ChartBuilder::on(&main)
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(xr.clone(), yr.clone())?;
    let xfmt = move |v: &f64| plain_label(*v, xspan);
    let yfmt = move |v: &f64| plain_label(*v, yspan);
    chart
        .configure_mesh()
        .label_style(("sans-serif", LABEL_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .disable_mesh()
        .x_desc(map.x_label.as_str())
        .y_desc(map.y_label.as_str())
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .draw()?;
    chart.draw_series(cells.iter().zip(&values).map(|(c, v)| {
        let [r, g, b] = viridis((v - lo) / span);
        Rectangle::new(
            [
                (c.0 - dx / 2.0, c.1 - dy / 2.0),
                (c.0 + dx / 2.0, c.1 + dy / 2.0),
            ],
            RGBColor(r, g, b).filled(),
        )
    }))?;
    if let Some(lines) = &map.lines {
        let k0 = (xr.start / lines.period).ceil() as i64;
        let k1 = (xr.end / lines.period).floor() as i64;
        for k in k0..=k1.min(k0 + 1000) {
            let x = k as f64 * lines.period;
            chart.draw_series(DashedLineSeries::new(
                [(x, yr.start), (x, yr.end)],
                10,
                6,
                WHITE.stroke_width(3),
            ))?;
        }
        // A sample of the line on a dark patch of the colormap.
        let [r, g, b] = viridis(0.15);
        footer.draw(&Rectangle::new(
            [(76, 2), (110, 22)],
            RGBColor(r, g, b).filled(),
        ))?;
        for x in [80, 96] {
            footer.draw(&PathElement::new(
                vec![(x, 12), (x + 10, 12)],
                WHITE.stroke_width(3),
            ))?;
        }
        footer.draw(&Text::new(
            format!("white dashed lines: {}", lines.label),
            (116, 4),
            ("sans-serif", 15),
        ))?;
    }
    // The colour bar: the same vertical extent as the map's plotting area.
    let mut bar_chart = ChartBuilder::on(&bar)
        .margin(12)
        .margin_left(6)
        .margin_right(10)
        .x_label_area_size(45)
        .right_y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..(lo + span))?;
    let (ticks_v, step) = ticks(lo, lo + span, 6);
    let bar_fmt = move |v: &f64| crate::ticks::tick_label(*v, step);
    bar_chart
        .configure_mesh()
        .label_style(("sans-serif", LABEL_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .disable_mesh()
        .disable_x_axis()
        .y_labels(ticks_v.len().max(2))
        .y_label_formatter(&bar_fmt)
        .y_desc(map.value_label.as_str())
        .draw()?;
    let n = 256;
    bar_chart.draw_series((0..n).map(|k| {
        let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
        let [r, g, bl] = viridis((a + b) / 2.0);
        Rectangle::new(
            [(0.0, lo + a * span), (1.0, lo + b * span)],
            RGBColor(r, g, bl).filled(),
        )
    }))?;
    bar_chart.draw_series(std::iter::once(Rectangle::new(
        [(0.0, lo), (1.0, lo + span)],
        BLACK.stroke_width(1),
    )))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells() -> Vec<(f64, f64, f64)> {
        let mut v = Vec::new();
        for i in 0..20 {
            for j in 0..10 {
                let x = 6.3 * i as f64 / 19.0;
                let y = -0.3 + 0.6 * j as f64 / 9.0;
                v.push((x, y, 1e-9 + x.sin().powi(2) * 1e-3));
            }
        }
        v
    }

    #[test]
    fn the_heat_map_has_a_colour_bar_with_a_scale() {
        let dir = std::env::temp_dir().join(format!("nh-viz-heat-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let cells = cells();
        let map = HeatMap {
            title: "σ-map".into(),
            x_label: "theta2 [rad]".into(),
            y_label: "p3 [kg m²/s]".into(),
            value_label: "log10 ratio".into(),
            cells: &cells,
            grid: (20, 10),
            log10: true,
            lines: Some(VerticalLines {
                period: std::f64::consts::PI,
                label: "S".into(),
            }),
        };
        let png = dir.join("h.png");
        write_heat_map(&png, &map).expect("map");
        let img = image::open(&png).expect("png").to_rgb8();
        assert_eq!((img.width(), img.height()), HEAT_SIZE);
        // The bar strip (right) holds a column of viridis colours from dark
        // (bottom) to light (top).
        let x_bar = (HEAT_SIZE.0 - BAR_STRIP + 6 + 12 + 8..HEAT_SIZE.0 - 70 - 10 - 4)
            .find(|&x| {
                let p = img.get_pixel(x, HEAT_SIZE.1 / 2).0;
                p != [255, 255, 255] && p != [0, 0, 0]
            })
            .expect("a colour bar right of the map");
        let column: Vec<[u8; 3]> = (60..HEAT_SIZE.1 - 100)
            .map(|y| img.get_pixel(x_bar + 3, y).0)
            .filter(|p| *p != [255, 255, 255] && *p != [0, 0, 0])
            .collect();
        assert!(column.len() > 300, "bar of {} px", column.len());
        let l: Vec<f64> = column
            .iter()
            .map(|c| crate::colormap::lightness(*c))
            .collect();
        assert!(
            l[0] > 80.0 && l[l.len() - 1] < 25.0,
            "{} … {}",
            l[0],
            l[l.len() - 1]
        );
        // The scale is labelled, in plain numbers.
        let svg = dir.join("h.svg");
        write_heat_map(&svg, &map).expect("svg map");
        let text = std::fs::read_to_string(&svg).expect("svg");
        let texts = crate::svg_texts(&text);
        for needle in [
            "log10 ratio",
            "-4",
            "-8",
            "white dashed lines: S",
            "theta2 [rad]",
        ] {
            assert!(
                texts.iter().any(|t| t == needle),
                "no '{needle}' in {texts:?}"
            );
        }
        let empty = HeatMap { cells: &[], ..map };
        assert!(write_heat_map(&png, &empty).is_err());
    }
}
