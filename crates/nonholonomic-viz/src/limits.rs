//! Plan limits in pictures (issue 13): the range outside a bound shaded on
//! a time plot's panel, obstacles (the regions h < 0 of path constraints)
//! filled light red under a ground track, bounds on a ground track's
//! coordinates as dashed lines. Everything is clipped to the plotting area.

use nonholonomic::plan::Bound;
use nonholonomic_models::scene::Obstacle;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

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

/// A point in chart coordinates.
type P = (f64, f64);

/// Twice the signed area of `ring` (positive counterclockwise).
fn signed_area2(ring: &[P]) -> f64 {
    let n = ring.len();
    (0..n)
        .map(|k| {
            let (a, b) = (ring[k], ring[(k + 1) % n]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum()
}

/// Whether `p` lies inside `ring` (even–odd rule).
fn contains(ring: &[P], p: P) -> bool {
    let n = ring.len();
    let mut inside = false;
    for k in 0..n {
        let (a, b) = (ring[k], ring[(k + 1) % n]);
        if (a.1 > p.1) != (b.1 > p.1) && p.0 < a.0 + (p.1 - a.1) / (b.1 - a.1) * (b.0 - a.0) {
            inside = !inside;
        }
    }
    inside
}

/// `outer` with `hole` cut out through a slit between their closest
/// corners (one simple polygon, for filling).
fn bridge(outer: &[P], hole: &[P]) -> Vec<P> {
    let d = |a: P, b: P| (a.0 - b.0).powi(2) + (a.1 - b.1).powi(2);
    let mut best = (0, 0, f64::INFINITY);
    for (i, &a) in outer.iter().enumerate() {
        for (j, &b) in hole.iter().enumerate() {
            if d(a, b) < best.2 {
                best = (i, j, d(a, b));
            }
        }
    }
    let (i, j, _) = best;
    let mut out = outer[..=i].to_vec();
    out.extend_from_slice(&hole[j..]);
    out.extend_from_slice(&hole[..=j]);
    out.extend_from_slice(&outer[i..]);
    out
}

/// The rings of a region (counterclockwise outlines, clockwise holes) as
/// simple polygons to fill: each hole bridged into the smallest outline
/// holding it.
pub(crate) fn fill_shapes(rings: &[Vec<P>]) -> Vec<Vec<P>> {
    let (outer, holes): (Vec<&Vec<P>>, Vec<&Vec<P>>) = rings
        .iter()
        .filter(|r| r.len() >= 3)
        .partition(|r| signed_area2(r) > 0.0);
    let mut shapes: Vec<Vec<P>> = outer.iter().map(|r| r.to_vec()).collect();
    for hole in holes {
        let owner = outer
            .iter()
            .enumerate()
            .filter(|(_, r)| contains(r, hole[0]))
            .min_by(|a, b| signed_area2(a.1).total_cmp(&signed_area2(b.1)))
            .map(|(k, _)| k);
        if let Some(k) = owner {
            shapes[k] = bridge(&shapes[k], hole);
        }
    }
    shapes
}

/// The parts of `ring` that are the contour h = 0: its edges, less those
/// running along the border of the sampling window `w` (x0, x1, y0, y1).
pub(crate) fn contour_lines(ring: &[P], w: [f64; 4]) -> Vec<Vec<P>> {
    let n = ring.len();
    let eps = 1e-9 * (w[1] - w[0]).abs().max((w[3] - w[2]).abs());
    let on = |v: f64, c: f64| (v - c).abs() <= eps;
    let border = |a: P, b: P| {
        (on(a.0, w[0]) && on(b.0, w[0]))
            || (on(a.0, w[1]) && on(b.0, w[1]))
            || (on(a.1, w[2]) && on(b.1, w[2]))
            || (on(a.1, w[3]) && on(b.1, w[3]))
    };
    let skip: Vec<bool> = (0..n).map(|k| border(ring[k], ring[(k + 1) % n])).collect();
    let Some(first) = skip.iter().position(|s| *s) else {
        let mut closed = ring.to_vec();
        closed.extend(ring.first().copied());
        return vec![closed];
    };
    let mut lines = Vec::new();
    let mut line: Vec<P> = Vec::new();
    for k in (first + 1..=first + n).map(|k| k % n) {
        if skip[k] {
            if line.len() >= 2 {
                lines.push(std::mem::take(&mut line));
            }
            line.clear();
        } else {
            if line.is_empty() {
                line.push(ring[k]);
            }
            line.push(ring[(k + 1) % n]);
        }
    }
    if line.len() >= 2 {
        lines.push(line);
    }
    lines
}

/// The segment a–b clipped to the box `x` × `y` (Liang–Barsky).
fn clip_segment(a: P, b: P, x: (f64, f64), y: (f64, f64)) -> Option<(P, P)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x.0),
        (dx, x.1 - a.0),
        (-dy, a.1 - y.0),
        (dy, y.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then(|| {
        let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
        (at(t0), at(t1))
    })
}

/// The parts of the polyline `line` inside the box `x` × `y`.
pub(crate) fn clip_polyline(line: &[P], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<P>> {
    let mut out: Vec<Vec<P>> = Vec::new();
    let mut current: Vec<P> = Vec::new();
    for w in line.windows(2) {
        match clip_segment(w[0], w[1], x, y) {
            Some((a, b)) => {
                if current.last() != Some(&a) {
                    if current.len() >= 2 {
                        out.push(std::mem::take(&mut current));
                    }
                    current = vec![a];
                }
                current.push(b);
            }
            None => {
                if current.len() >= 2 {
                    out.push(std::mem::take(&mut current));
                }
                current.clear();
            }
        }
    }
    if current.len() >= 2 {
        out.push(current);
    }
    out
}

/// Fill `obstacles` light red with a darker outline (the contour h = 0),
/// their world coordinates multiplied by `scale` (e.g. m → mm) and clipped
/// to the chart's ranges `x` × `y`; the first carries the key entry
/// [`OBSTACLE_LABEL`]. Returns whether any is visible.
pub(crate) fn draw_obstacles<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    obstacles: &[Obstacle],
    scale: f64,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<bool, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut labelled = false;
    for o in obstacles {
        let rings: Vec<Vec<P>> = o
            .polygons
            .iter()
            .map(|r| r.iter().map(|p| (p[0] * scale, p[1] * scale)).collect())
            .collect();
        for shape in fill_shapes(&rings) {
            let clipped = clip_polygon(&shape, x, y);
            if clipped.len() < 3 {
                continue;
            }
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
        }
        let window = o.window.map(|v| v * scale);
        let lines = rings.iter().flat_map(|r| contour_lines(r, window));
        for line in lines.flat_map(|l| clip_polyline(&l, x, y)) {
            chart.draw_series(LineSeries::new(line, OBSTACLE_EDGE.stroke_width(1)))?;
        }
    }
    Ok(labelled)
}

/// Dashed lines at the bounds of a ground track's coordinates (`index` 0:
/// vertical lines at limits of the horizontal coordinate, 1: horizontal
/// ones), world coordinates times `scale`, within the ranges `x` × `y`;
/// the first carries the key entry [`LIMITS_LABEL`]. Returns whether any
/// is visible.
pub(crate) fn draw_bounds<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    bounds: &[Bound],
    scale: f64,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<bool, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let levels = |axis: usize| {
        bounds
            .iter()
            .filter(move |b| b.index == axis)
            .flat_map(|b| [b.lower, b.upper])
            .flatten()
            .map(move |v| v * scale)
    };
    let vertical = levels(0)
        .filter(|v| (x.0..=x.1).contains(v))
        .map(|v| [(v, y.0), (v, y.1)]);
    let horizontal = levels(1)
        .filter(|v| (y.0..=y.1).contains(v))
        .map(|v| [(x.0, v), (x.1, v)]);
    let style = OBSTACLE_EDGE.mix(0.9).stroke_width(2);
    let mut any = false;
    for line in vertical.chain(horizontal) {
        let s = chart.draw_series(DashedLineSeries::new(line, 8, 5, style))?;
        if !any {
            s.label(LIMITS_LABEL)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        any = true;
    }
    Ok(any)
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
    fn holes_are_bridged_into_their_outline_and_borders_are_no_contour() {
        let outer = vec![(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)];
        let hole = vec![(-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (1.0, -1.0)];
        let shapes = fill_shapes(&[outer.clone(), hole.clone()]);
        assert_eq!(shapes.len(), 1);
        assert!((area(&shapes[0]) - 12.0).abs() < 1e-12, "{:?}", shapes[0]);
        // The outline is the sampling window's border: no contour; the hole
        // is one closed contour.
        let w = [-2.0, 2.0, -2.0, 2.0];
        assert!(contour_lines(&outer, w).is_empty());
        let lines = contour_lines(&hole, w);
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].len(), 5);
        // A region cut by the window's right side: the cut is no contour.
        let cut = vec![(1.0, -1.0), (2.0, -1.0), (2.0, 1.0), (1.0, 1.0)];
        let lines = contour_lines(&cut, w);
        assert_eq!(
            lines,
            vec![vec![(2.0, 1.0), (1.0, 1.0), (1.0, -1.0), (2.0, -1.0)]]
        );
        // Clipped to a view: the part inside.
        let parts = clip_polyline(&lines[0], (0.0, 3.0), (0.0, 3.0));
        assert_eq!(parts, vec![vec![(2.0, 1.0), (1.0, 1.0), (1.0, 0.0)]]);
    }

    #[test]
    fn near_limits_widen_the_range_far_ones_do_not() {
        let (lo, hi) = extend_range((0.0, 1.0), [1.2, -3.0].into_iter());
        assert!(hi > 1.2 && hi < 1.3, "{hi}");
        assert_eq!(lo, 0.0);
        assert_eq!(extend_range((0.0, 1.0), [0.5].into_iter()), (0.0, 1.0));
    }
}
