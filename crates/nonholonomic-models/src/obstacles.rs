//! Obstacles for ground-track drawings (issue 13): a path constraint
//! h(q) ≥ 0 that reads only the two states (i, j) a drawing shows is a
//! region of that plane, and its forbidden part {h < 0} is drawn under the
//! motion.
//!
//! [`negative_region`] samples a function on a grid over a window and
//! extracts the boundary of {f < 0} by marching squares (linear
//! interpolation on the cell edges, saddles resolved by the cell centre),
//! as closed rings clipped at the window. [`plane_limits`] does it for each
//! constraint of a plan that reads only the drawing's coordinates (the
//! other states held at the start), on a window around the path that grows
//! until the regions near it are whole.

use std::collections::BTreeMap;

use nonholonomic::plan::{Bound, Constraints, PathLimit};

use crate::scene::{Obstacle, Point};

/// Cells per side of the sampling grid.
pub const GRID: usize = 120;
/// How often the sampling window may double when a region leaves it.
const GROWTHS: usize = 3;

/// A window [x0, x1] × [y0, y1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Horizontal range.
    pub x: (f64, f64),
    /// Vertical range.
    pub y: (f64, f64),
}

impl Window {
    /// As `[x0, x1, y0, y1]`.
    pub fn corners(&self) -> [f64; 4] {
        [self.x.0, self.x.1, self.y.0, self.y.1]
    }

    /// The square of half side `half` around `c`.
    fn around(c: Point, half: f64) -> Self {
        Self {
            x: (c[0] - half, c[0] + half),
            y: (c[1] - half, c[1] + half),
        }
    }
}

/// The boundary of {f < 0} inside `window` as closed rings (the last
/// corner joins the first): f sampled at the nodes of an `n` × `n` grid,
/// the zero contour by marching squares; the window's border closes a
/// region that leaves it. Rings run counterclockwise around the region
/// (holes, allowed islands inside it, clockwise). A value that is not a
/// finite number counts as allowed.
pub fn negative_region(
    mut f: impl FnMut(f64, f64) -> f64,
    window: Window,
    n: usize,
) -> Vec<Vec<Point>> {
    let grid = Grid::sample(&mut f, window, n.max(2));
    let segments = grid.segments();
    chain(&segments)
        .into_iter()
        .map(|keys| simplify(keys.iter().map(|&k| grid.point(k)).collect()))
        .filter(|r| r.len() >= 3)
        .collect()
}

/// Samples on the grid's nodes, ringed by a row of allowed nodes at the
/// border's positions, so that every contour closes (along the border).
struct Grid {
    /// Nodes per side (n + 1 inside, one each side of the ring).
    m: usize,
    xs: Vec<f64>,
    ys: Vec<f64>,
    values: Vec<f64>,
}

impl Grid {
    fn sample(f: &mut impl FnMut(f64, f64) -> f64, w: Window, n: usize) -> Self {
        let m = n + 3;
        let coord = |(a, b): (f64, f64), k: usize| {
            let k = k.clamp(1, n + 1) - 1;
            a + (b - a) * k as f64 / n as f64
        };
        let xs: Vec<f64> = (0..m).map(|i| coord(w.x, i)).collect();
        let ys: Vec<f64> = (0..m).map(|j| coord(w.y, j)).collect();
        let mut values = vec![1.0; m * m];
        for j in 1..m - 1 {
            for i in 1..m - 1 {
                let v = f(xs[i], ys[j]);
                values[j * m + i] = if v.is_finite() { v } else { 0.0 };
            }
        }
        Self { m, xs, ys, values }
    }

    fn value(&self, (i, j): (usize, usize)) -> f64 {
        self.values[j * self.m + i]
    }

    /// The key of the edge from node (i, j) to the right (`up` false) or up.
    fn edge(&self, (i, j): (usize, usize), up: bool) -> usize {
        2 * (j * self.m + i) + usize::from(up)
    }

    /// Where the zero contour crosses edge `key` (linear interpolation).
    fn point(&self, key: usize) -> Point {
        let node = key / 2;
        let (i, j) = (node % self.m, node / self.m);
        let (i1, j1) = if key % 2 == 1 { (i, j + 1) } else { (i + 1, j) };
        let (a, b) = (self.value((i, j)), self.value((i1, j1)));
        let t = if a == b { 0.5 } else { a / (a - b) };
        [
            self.xs[i] + t * (self.xs[i1] - self.xs[i]),
            self.ys[j] + t * (self.ys[j1] - self.ys[j]),
        ]
    }

    /// The oriented contour segments (edge → edge, the region on the left)
    /// of every cell, keyed by their start.
    fn segments(&self) -> BTreeMap<usize, usize> {
        let mut out = BTreeMap::new();
        for j in 0..self.m - 1 {
            for i in 0..self.m - 1 {
                self.cell((i, j), &mut out);
            }
        }
        out
    }

    /// The segments of cell (i, j): corners counterclockwise from the lower
    /// left, edge k between corners k and k + 1. Each run of inside corners
    /// gives one segment from the edge after the run to the edge before it;
    /// a saddle whose centre is inside joins its two inside corners instead
    /// (a segment around each outside corner).
    fn cell(&self, (i, j): (usize, usize), out: &mut BTreeMap<usize, usize>) {
        let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
        let inside = corners.map(|c| self.value(c) < 0.0);
        let count = inside.iter().filter(|v| **v).count();
        if count == 0 || count == 4 {
            return;
        }
        let edges = [
            self.edge((i, j), false),
            self.edge((i + 1, j), true),
            self.edge((i, j + 1), false),
            self.edge((i, j), true),
        ];
        let saddle = count == 2 && inside[0] == inside[2];
        let centre = corners.iter().map(|&c| self.value(c)).sum::<f64>() / 4.0;
        // Runs of `kind` corners; inside runs go after → before, outside
        // runs before → after (both keep the region on the left).
        let kind = !(saddle && centre < 0.0);
        for k in 0..4 {
            if inside[k] != kind || inside[(k + 1) % 4] == kind {
                continue;
            }
            let mut s = k;
            while inside[(s + 3) % 4] == kind {
                s = (s + 3) % 4;
            }
            let (after, before) = (edges[k], edges[(s + 3) % 4]);
            if kind {
                out.insert(after, before);
            } else {
                out.insert(before, after);
            }
        }
    }
}

/// The closed chains of `segments` (start → end), as edge keys; a chain
/// that does not close is dropped.
fn chain(segments: &BTreeMap<usize, usize>) -> Vec<Vec<usize>> {
    let mut left = segments.clone();
    let mut rings = Vec::new();
    while let Some((&first, _)) = left.iter().next() {
        let mut ring = vec![first];
        let mut at = first;
        let closed = loop {
            let Some(next) = left.remove(&at) else {
                break false;
            };
            if next == first {
                break true;
            }
            ring.push(next);
            at = next;
        };
        if closed {
            rings.push(ring);
        }
    }
    rings
}

/// `ring` without repeated corners and without corners on a straight line
/// between their neighbours (the runs along the window's border).
fn simplify(ring: Vec<Point>) -> Vec<Point> {
    let scale = ring
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    let eps = 1e-12 * scale;
    let mut pts: Vec<Point> = Vec::with_capacity(ring.len());
    for p in ring {
        if pts
            .last()
            .is_none_or(|q| (p[0] - q[0]).abs() > eps || (p[1] - q[1]).abs() > eps)
        {
            pts.push(p);
        }
    }
    while pts.len() > 1
        && pts
            .first()
            .zip(pts.last())
            .is_some_and(|(a, b)| same(a, b, eps))
    {
        pts.pop();
    }
    let n = pts.len();
    if n < 3 {
        return pts;
    }
    (0..n)
        .filter(|&k| {
            let (a, b, c) = (pts[(k + n - 1) % n], pts[k], pts[(k + 1) % n]);
            let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
            cross.abs() > eps * scale
        })
        .map(|k| pts[k])
        .collect()
}

fn same(a: &Point, b: &Point, eps: f64) -> bool {
    (a[0] - b[0]).abs() <= eps && (a[1] - b[1]).abs() <= eps
}

/// Whether `ring` touches the border of `w` (is cut by it).
pub fn touches(ring: &[Point], w: &Window) -> bool {
    let eps = 1e-9 * (w.x.1 - w.x.0).abs().max((w.y.1 - w.y.0).abs());
    ring.iter().any(|p| {
        (p[0] - w.x.0).abs() <= eps
            || (p[0] - w.x.1).abs() <= eps
            || (p[1] - w.y.0).abs() <= eps
            || (p[1] - w.y.1).abs() <= eps
    })
}

/// The centre and half size (the larger half side, at least a tiny
/// positive number) of the bounding box of `path`.
fn path_box(path: &[Point]) -> Option<(Point, f64)> {
    let mut b = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in path.iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
        b = [
            b[0].min(p[0]),
            b[1].max(p[0]),
            b[2].min(p[1]),
            b[3].max(p[1]),
        ];
    }
    if !b[0].is_finite() || !b[2].is_finite() {
        return None;
    }
    let c = [(b[0] + b[1]) / 2.0, (b[2] + b[3]) / 2.0];
    let half = ((b[1] - b[0]).max(b[3] - b[2]) / 2.0)
        .max(1e-3 * (c[0].abs() + c[1].abs()))
        .max(1e-9);
    Some((c, half))
}

/// The obstacle of `limit` in the plane of states `plane`, if it reads only
/// them (and at least one): {h < 0} with the other states at `base`, on a
/// window three path sizes around `c` that doubles (up to [`GROWTHS`]
/// times) while a region leaves it.
fn obstacle(
    limit: &PathLimit,
    plane: [usize; 2],
    base: &[f64],
    (c, half): (Point, f64),
) -> Option<Obstacle> {
    let reads = limit.h.reads()?;
    if reads.is_empty() || reads.iter().any(|i| !plane.contains(i)) {
        return None;
    }
    if plane.iter().any(|&i| i >= base.len()) {
        return None;
    }
    let mut q = base.to_vec();
    let mut h = |a: f64, b: f64| {
        q[plane[0]] = a;
        q[plane[1]] = b;
        limit.h.value(&q)
    };
    let mut size = 3.0 * half;
    let mut attempt = 0;
    loop {
        let w = Window::around(c, size);
        let rings = negative_region(&mut h, w, GRID);
        if attempt == GROWTHS || !rings.iter().any(|r| touches(r, &w)) {
            return (!rings.is_empty()).then(|| Obstacle {
                name: limit.name.clone(),
                text: limit.text.clone(),
                polygons: rings,
                window: w.corners(),
            });
        }
        size *= 2.0;
        attempt += 1;
    }
}

/// What a drawing of the plane of states `plane` = (i, j) shows of the
/// plan's `limits` along `path` (the drawn (qᵢ, qⱼ)): the obstacles
/// {h < 0} of the path constraints that read only qᵢ and qⱼ (the other
/// states held at `base`, the start), and the state bounds on qᵢ and qⱼ
/// (`index` 0: the horizontal axis, 1: the vertical one). A constraint
/// that reads other states, or whose reads are unknown, is not drawn.
pub fn plane_limits(
    limits: &Constraints,
    plane: [usize; 2],
    base: &[f64],
    path: &[Point],
) -> (Vec<Obstacle>, Vec<Bound>) {
    let obstacles = match path_box(path) {
        Some(b) => limits
            .path
            .iter()
            .filter_map(|l| obstacle(l, plane, base, b))
            .collect(),
        None => Vec::new(),
    };
    let bounds = limits
        .state_bounds
        .iter()
        .filter_map(|b| {
            let axis = plane.iter().position(|&i| i == b.index)?;
            Some(Bound {
                index: axis,
                ..b.clone()
            })
        })
        .collect();
    (obstacles, bounds)
}

/// The corners of the obstacles a drawing of `path` shows in full: those of
/// the rings that are whole (not cut by their sampling window) and lie
/// within the path's size of its bounding box.
pub fn extent_points(obstacles: &[Obstacle], path: &[Point]) -> Vec<Point> {
    let Some((c, half)) = path_box(path) else {
        return Vec::new();
    };
    let reach = 3.0 * half;
    obstacles
        .iter()
        .flat_map(|o| {
            let [x0, x1, y0, y1] = o.window;
            let w = Window {
                x: (x0, x1),
                y: (y0, y1),
            };
            o.polygons.iter().filter(move |r| !touches(r, &w))
        })
        .filter(|r| {
            let near = |p: &Point| (p[0] - c[0]).abs() <= reach && (p[1] - c[1]).abs() <= reach;
            r.iter().any(near)
        })
        .flatten()
        .copied()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    use crate::file_model::StateExpression;

    fn area(p: &[Point]) -> f64 {
        let n = p.len();
        (0..n)
            .map(|k| {
                let (a, b) = (p[k], p[(k + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            / 2.0
    }

    fn window(x0: f64, x1: f64, y0: f64, y1: f64) -> Window {
        Window {
            x: (x0, x1),
            y: (y0, y1),
        }
    }

    #[test]
    fn a_disc_is_one_closed_counterclockwise_ring_on_its_circle() {
        let (a, b, r) = (0.3, -0.2, 0.7);
        let w = window(-1.0, 1.5, -1.2, 1.0);
        let rings = negative_region(|x, y| (x - a).powi(2) + (y - b).powi(2) - r * r, w, GRID);
        assert_eq!(rings.len(), 1, "{rings:?}");
        let ring = &rings[0];
        assert!(ring.len() > 40, "{}", ring.len());
        // Every corner within a grid cell of the circle.
        let cell = (w.x.1 - w.x.0).max(w.y.1 - w.y.0) / GRID as f64;
        for p in ring {
            let d = ((p[0] - a).hypot(p[1] - b) - r).abs();
            assert!(d < cell, "{p:?} is {d} off the circle (cell {cell})");
        }
        let pi_r2 = std::f64::consts::PI * r * r;
        assert!(
            ((area(ring) - pi_r2) / pi_r2).abs() < 0.02,
            "{}",
            area(ring)
        );
        assert!(!touches(ring, &w));
    }

    #[test]
    fn regions_leaving_the_window_are_closed_along_its_border() {
        // The half plane x < 0 in [-1, 1]²: the rectangle [-1, 0] × [-1, 1].
        let w = window(-1.0, 1.0, -1.0, 1.0);
        let rings = negative_region(|x, _| x, w, 50);
        assert_eq!(rings.len(), 1);
        assert!((area(&rings[0]) - 2.0).abs() < 0.05, "{:?}", rings[0]);
        assert!(touches(&rings[0], &w));
        // Corners only (the border's straight runs are simplified away).
        assert!(rings[0].len() <= 6, "{:?}", rings[0]);
        // Stay inside the unit disc: the forbidden region is the window
        // minus the disc, an outer ring and a clockwise hole.
        let mut rings = negative_region(
            |x, y| 1.0 - x * x - y * y,
            window(-2.0, 2.0, -2.0, 2.0),
            GRID,
        );
        rings.sort_by(|p, q| area(q).total_cmp(&area(p)));
        assert_eq!(rings.len(), 2);
        assert!((area(&rings[0]) - 16.0).abs() < 1e-9);
        assert!((area(&rings[1]) + std::f64::consts::PI).abs() < 0.05);
        // Nothing forbidden, nothing everywhere-finite: no rings.
        assert!(negative_region(|_, _| 1.0, w, 10).is_empty());
        assert!(negative_region(|_, _| f64::NAN, w, 10).is_empty());
    }

    #[test]
    fn two_discs_apart_are_two_rings_overlapping_ones_one() {
        let w = window(-2.0, 2.0, -1.0, 1.0);
        let two = |x: f64, y: f64| {
            ((x - 0.5).powi(2) + y * y - 0.15).min((x + 0.5).powi(2) + y * y - 0.15)
        };
        assert_eq!(negative_region(two, w, 40).len(), 2);
        let one =
            |x: f64, y: f64| ((x - 0.5).powi(2) + y * y - 0.3).min((x + 0.5).powi(2) + y * y - 0.3);
        assert_eq!(negative_region(one, w, 40).len(), 1);
    }

    fn limit(text: &str) -> PathLimit {
        let states = ["x", "y", "theta"].map(String::from);
        PathLimit {
            name: text.into(),
            text: text.into(),
            h: Arc::new(StateExpression::new(text, &states, &[]).expect("expr")),
        }
    }

    #[test]
    fn only_constraints_on_the_drawn_plane_are_obstacles_and_whole_near_ones_widen_the_view() {
        let limits = Constraints {
            state_bounds: vec![
                Bound {
                    name: "y".into(),
                    index: 1,
                    lower: Some(-1.0),
                    upper: None,
                },
                Bound {
                    name: "theta".into(),
                    index: 2,
                    lower: Some(-1.0),
                    upper: Some(1.0),
                },
            ],
            input_bounds: Vec::new(),
            path: vec![
                limit("(x - 1)^2 + (y - 1.2)^2 - 1"),
                limit("theta + 3"),
                limit("x + theta"),
                limit("2"),
            ],
        };
        let path: Vec<Point> = (0..=20).map(|k| [0.1 * k as f64, 0.1]).collect();
        let (obstacles, bounds) = plane_limits(&limits, [0, 1], &[0.0, 0.6, 0.0], &path);
        assert_eq!(obstacles.len(), 1, "{obstacles:?}");
        assert_eq!(obstacles[0].polygons.len(), 1);
        assert_eq!(
            bounds,
            vec![Bound {
                name: "y".into(),
                index: 1,
                lower: Some(-1.0),
                upper: None,
            }]
        );
        // The disc reaches y = 2.2, beyond the path's box: it is whole and
        // near, so a drawing shows it in full.
        let pts = extent_points(&obstacles, &path);
        let top = pts.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
        assert!((top - 2.2).abs() < 0.05, "{top}");
        // The same plane in the other order: y horizontal.
        let (swapped, _) = plane_limits(&limits, [1, 0], &[0.0, 0.6, 0.0], &path);
        let right = swapped[0].polygons[0]
            .iter()
            .map(|p| p[0])
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((right - 2.2).abs() < 0.05, "{right}");
        // In the plane (x, theta) the disc is not drawn, x + theta is.
        let (other, _) = plane_limits(&limits, [0, 2], &[0.0, 0.6, 0.0], &path);
        let names: Vec<&str> = other.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["x + theta"]);
    }
}
