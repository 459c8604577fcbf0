//! Plan limits in pictures (issue 13): the range outside a bound shaded on
//! a time plot's panel, obstacles (the regions h < 0 of path constraints)
//! filled light red under a ground track, bounds on a ground track's
//! coordinates as dashed lines. Everything is clipped to the plotting area.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::DrawResult;

/// Fill and outline of obstacles.
pub(crate) const OBSTACLE_FILL: RGBColor = RGBColor(244, 190, 190);
pub(crate) const OBSTACLE_EDGE: RGBColor = RGBColor(178, 34, 34);
/// The key text of obstacles.
pub(crate) const OBSTACLE_LABEL: &str = "obstacle (h < 0)";
/// The key text of bounds.
pub(crate) const LIMITS_LABEL: &str = "limits";
/// How far beyond the data a limit may widen a panel's range, as a
/// fraction of the data's (padded) range on each side: a limit further away
/// is off the scale, so that the data keep at least half the panel.
pub(crate) const LIMIT_REACH: f64 = 0.5;

/// A chart in world coordinates.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The range `(lo, hi)` widened to show the `levels` within
/// [`LIMIT_REACH`] of it (with a little room beyond them).
pub(crate) fn extend_range((lo, hi): (f64, f64), levels: impl Iterator<Item = f64>) -> (f64, f64) {
    let span = hi - lo;
    let (mut a, mut b) = (lo, hi);
    for v in levels.filter(|v| v.is_finite()) {
        if v < a && v >= lo - LIMIT_REACH * span {
            a = v - 0.04 * span;
        }
        if v > b && v <= hi + LIMIT_REACH * span {
            b = v + 0.04 * span;
        }
    }
    (a, b)
}

/// The part of the polygon `poly` inside the box `x` × `y`
/// (Sutherland–Hodgman; empty when none is).
pub(crate) fn clip_polygon(poly: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<(f64, f64)> {
    // Each side as (inside test, crossing point of a segment with it).
    type Side = (fn((f64, f64), f64) -> bool, usize, f64);
    let sides: [Side; 4] = [
        (|p, c| p.0 >= c, 0, x.0),
        (|p, c| p.0 <= c, 0, x.1),
        (|p, c| p.1 >= c, 1, y.0),
        (|p, c| p.1 <= c, 1, y.1),
    ];
    let mut out = poly.to_vec();
    for (inside, axis, c) in sides {
        let input = std::mem::take(&mut out);
        let Some(&last) = input.last() else {
            return Vec::new();
        };
        let mut prev = last;
        for &p in &input {
            let (pin, qin) = (inside(p, c), inside(prev, c));
            if pin != qin {
                out.push(crossing(prev, p, axis, c));
            }
            if pin {
                out.push(p);
            }
            prev = p;
        }
    }
    out
}

/// Where the segment a–b crosses the line coordinate `axis` = `c`.
fn crossing(a: (f64, f64), b: (f64, f64), axis: usize, c: f64) -> (f64, f64) {
    let (ua, ub) = if axis == 0 { (a.0, b.0) } else { (a.1, b.1) };
    let s = if ub == ua { 0.0 } else { (c - ua) / (ub - ua) };
    let p = (a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1));
    if axis == 0 { (c, p.1) } else { (p.0, c) }
}

/// Shade the ranges v < `lower` and v > `upper` of a time plot over
/// [0, `t_end`] in `color` (light) with a dashed line at each limit, clipped
/// to the vertical range `(lo, hi)`. Returns whether any of it is visible.
pub(crate) fn draw_bound_band<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    t_end: f64,
    (lo, hi): (f64, f64),
    (lower, upper): (Option<f64>, Option<f64>),
    color: RGBColor,
) -> Result<bool, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut visible = false;
    let bands = [
        lower.filter(|l| *l > lo).map(|l| (lo, l.min(hi), l)),
        upper.filter(|u| *u < hi).map(|u| (u.max(lo), hi, u)),
    ];
    for (a, b, level) in bands.into_iter().flatten() {
        chart.draw_series(std::iter::once(Rectangle::new(
            [(0.0, b), (t_end, a)],
            color.mix(0.12).filled(),
        )))?;
        if (lo..=hi).contains(&level) {
            chart.draw_series(DashedLineSeries::new(
                [(0.0, level), (t_end, level)],
                6,
                4,
                color.mix(0.8).stroke_width(1),
            ))?;
        }
        visible = true;
    }
    Ok(visible)
}

/// Fill `polygons` (chart coordinates) light red with a darker outline,
/// clipped to the chart's ranges `x` × `y`; the first carries the key
/// entry [`OBSTACLE_LABEL`]. Returns whether any is visible.
pub(crate) fn draw_obstacles<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    polygons: &[Vec<(f64, f64)>],
    x: (f64, f64),
    y: (f64, f64),
) -> Result<bool, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut labelled = false;
    for poly in polygons {
        let clipped = clip_polygon(poly, x, y);
        if clipped.len() < 3 {
            continue;
        }
        let mut outline = clipped.clone();
        outline.push(clipped[0]);
        let fill = chart.draw_series(std::iter::once(Polygon::new(
            clipped,
            OBSTACLE_FILL.filled(),
        )))?;
        if !labelled {
            fill.label(OBSTACLE_LABEL).legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 20, y + 6)], OBSTACLE_FILL.filled())
            });
            labelled = true;
        }
        chart.draw_series(LineSeries::new(outline, OBSTACLE_EDGE.stroke_width(1)))?;
    }
    Ok(labelled)
}

/// Dashed lines at the bounds of a ground track's coordinates: `x_bounds`
/// are vertical lines, `y_bounds` horizontal ones, within the ranges `x` ×
/// `y`; the first carries the key entry [`LIMITS_LABEL`].
pub(crate) fn draw_axis_bounds<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    x_bounds: &[f64],
    y_bounds: &[f64],
    x: (f64, f64),
    y: (f64, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let vertical = x_bounds
        .iter()
        .filter(|v| (x.0..=x.1).contains(*v))
        .map(|&v| [(v, y.0), (v, y.1)]);
    let horizontal = y_bounds
        .iter()
        .filter(|v| (y.0..=y.1).contains(*v))
        .map(|&v| [(x.0, v), (x.1, v)]);
    let style = OBSTACLE_EDGE.mix(0.9).stroke_width(2);
    for (k, line) in vertical.chain(horizontal).enumerate() {
        let s = chart.draw_series(DashedLineSeries::new(line, 8, 5, style))?;
        if k == 0 {
            s.label(LIMITS_LABEL)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(p: &[(f64, f64)]) -> f64 {
        let n = p.len();
        (0..n)
            .map(|k| {
                let (a, b) = (p[k], p[(k + 1) % n]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn polygons_are_clipped_to_the_box() {
        // A square [-1, 1]² clipped to [0, 2] × [0, 2]: the unit square.
        let sq = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
        let c = clip_polygon(&sq, (0.0, 2.0), (0.0, 2.0));
        assert!((area(&c) - 1.0).abs() < 1e-12, "{c:?}");
        assert!(
            c.iter()
                .all(|p| (0.0..=1.0).contains(&p.0) && (0.0..=1.0).contains(&p.1))
        );
        assert!(clip_polygon(&sq, (5.0, 6.0), (0.0, 1.0)).is_empty());
        assert!(clip_polygon(&[], (0.0, 1.0), (0.0, 1.0)).is_empty());
    }

    #[test]
    fn near_limits_widen_the_range_far_ones_do_not() {
        let (lo, hi) = extend_range((0.0, 1.0), [1.2, -3.0].into_iter());
        assert!(hi > 1.2 && hi < 1.3, "{hi}");
        assert_eq!(lo, 0.0);
        assert_eq!(extend_range((0.0, 1.0), [0.5].into_iter()), (0.0, 1.0));
    }
}
