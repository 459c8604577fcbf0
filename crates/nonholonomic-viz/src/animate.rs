//! Animations (GIF, one frame per scene frame) and stroboscopic SVG
//! pictures, drawn from the scene data of [`nonholonomic_models::scene`]:
//! planar [`Scene`]s and Chaplygin [`ManeuverView`]s.

use std::path::Path;

use nonholonomic_models::obstacles::extent_points;
use nonholonomic_models::scene::{ManeuverView, Point, Primitive, Scene};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ticks::{nice_step, plain_label, tick_label};
use crate::{DESC_FONT, DrawResult, Format, LABEL_FONT, VizError, draw_error, font, format_of};

/// Size of a planar scene's frames \[px\].
pub const SCENE_SIZE: (u32, u32) = (640, 640);
/// Size of a Chaplygin maneuver's frames \[px\].
pub const MANEUVER_SIZE: (u32, u32) = (1000, 780);
/// Delay between GIF frames [ms].
const DELAY_MS: u32 = 50;

const BODY: RGBColor = RGBColor(31, 119, 180);
const LINK: RGBColor = RGBColor(30, 30, 30);
const TRACE: RGBColor = RGBColor(214, 39, 40);
const MARKER: RGBColor = RGBColor(255, 127, 14);

/// Write an animation of `n` frames to `path`: a .gif gets `frame(root, k)`
/// for k = 0..n (one GIF frame each), an .svg gets one picture, `still(root)`.
fn render(
    path: &Path,
    size: (u32, u32),
    n: usize,
    mut frame: impl FnMut(&DrawingArea<BitMapBackend<'_>, Shift>, usize) -> DrawResult,
    still: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult,
) -> Result<(), VizError> {
    let fmt = format_of(path, &[Format::Gif, Format::Svg])?;
    font::register();
    let err = draw_error(path);
    match fmt {
        Format::Gif => write_gif(path, size, n, &mut frame)?,
        _ => {
            let root = SVGBackend::new(path, size).into_drawing_area();
            still(&root).map_err(&err)?;
            root.present().map_err(|e| err(e.into()))?;
        }
    }
    Ok(())
}

/// The frames `frame(root, k)`, k = 0..n, as a looping GIF on one global
/// palette: NeuQuant (the quantizer plotters' GIF backend runs on every
/// frame) trained once on the first and the last frame, every pixel mapped
/// to its nearest palette entry. The drawings have few colours (lines, fills,
/// text and their anti-aliased edges), which the first and last frames hold.
fn write_gif(
    path: &Path,
    size: (u32, u32),
    n: usize,
    frame: &mut impl FnMut(&DrawingArea<BitMapBackend<'_>, Shift>, usize) -> DrawResult,
) -> Result<(), VizError> {
    let err = draw_error(path);
    let gif_err = |e: gif::EncodingError| VizError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let (w, h) = size;
    let (gw, gh) = (
        u16::try_from(w).map_err(|_| VizError::BadInput(format!("frame width {w} > 65535")))?,
        u16::try_from(h).map_err(|_| VizError::BadInput(format!("frame height {h} > 65535")))?,
    );
    let pixels = w as usize * h as usize;
    let mut rgb = vec![0u8; 3 * pixels];
    let mut draw = |k: usize, rgb: &mut Vec<u8>| -> Result<(), VizError> {
        rgb.fill(255);
        let root = BitMapBackend::with_buffer(rgb, size).into_drawing_area();
        frame(&root, k).map_err(&err)?;
        root.present().map_err(|e| err(e.into()))
    };
    // The palette, from the first and the last frame.
    let mut sample = Vec::with_capacity(8 * pixels);
    for k in [0, n.saturating_sub(1)] {
        draw(k, &mut rgb)?;
        sample.extend(rgb.chunks_exact(3).flat_map(|c| [c[0], c[1], c[2], 255]));
    }
    let quant = color_quant::NeuQuant::new(10, 256, &sample);
    let palette = quant.color_map_rgb();
    let file = std::fs::File::create(path).map_err(|source| VizError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    })?;
    let mut encoder =
        gif::Encoder::new(std::io::BufWriter::new(file), gw, gh, &palette).map_err(gif_err)?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
    let mut indices = vec![0u8; pixels];
    for k in 0..n {
        draw(k, &mut rgb)?;
        for (i, c) in indices.iter_mut().zip(rgb.chunks_exact(3)) {
            *i = quant.index_of(&[c[0], c[1], c[2], 255]) as u8;
        }
        let frame = gif::Frame {
            width: gw,
            height: gh,
            delay: (DELAY_MS / 10) as u16,
            buffer: std::borrow::Cow::Borrowed(&indices),
            ..gif::Frame::default()
        };
        encoder.write_frame(&frame).map_err(gif_err)?;
    }
    Ok(())
}

fn check_scene(scene: &Scene) -> Result<(), VizError> {
    if scene.frames.is_empty() {
        return Err(VizError::BadInput("the scene has no frames".into()));
    }
    if scene.trace.len() != scene.frames.len() && !scene.trace.is_empty() {
        return Err(VizError::BadInput(format!(
            "the scene has {} frames but {} traced points",
            scene.frames.len(),
            scene.trace.len()
        )));
    }
    Ok(())
}

/// Draw `scene` into `path`: a .gif with one frame per scene frame, or an
/// .svg with a stroboscopic picture (nine frames, earlier ones lighter).
/// The scene's obstacles (light red, outlined) and bounds (dashed) lie
/// under the motion in every frame, with a key in a corner the path leaves
/// free. Returns the number of frames.
pub fn write_scene(path: &Path, scene: &Scene) -> Result<usize, VizError> {
    format_of(path, &[Format::Gif, Format::Svg])?;
    check_scene(scene)?;
    let ext = extent(scene);
    let n = scene.frames.len();
    render(
        path,
        SCENE_SIZE,
        n,
        |root, k| draw_frame(root, scene, ext, &[k], true),
        |root| {
            let step = (n / 8).max(1);
            let mut picked: Vec<usize> = (0..n).step_by(step).collect();
            if picked.last() != Some(&(n - 1)) {
                picked.push(n - 1);
            }
            draw_frame(root, scene, ext, &picked, false)
        },
    )?;
    Ok(n)
}

/// Frame `k` of `scene` as an RGB image of `size` (row-major, 3 bytes per
/// pixel), drawn as in the GIF of [`write_scene`].
pub fn render_scene_frame(scene: &Scene, k: usize, size: (u32, u32)) -> Result<Vec<u8>, VizError> {
    check_scene(scene)?;
    if size.0 == 0 || size.1 == 0 {
        return Err(VizError::BadInput(format!(
            "a frame of {} × {} pixels",
            size.0, size.1
        )));
    }
    if k >= scene.frames.len() {
        return Err(VizError::BadInput(format!(
            "frame {k} of a scene of {} frames",
            scene.frames.len()
        )));
    }
    font::register();
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        let ext = extent(scene);
        let err = |e: Box<dyn std::error::Error>| VizError::Draw {
            path: "frame buffer".into(),
            message: e.to_string(),
        };
        draw_frame(&root, scene, ext, &[k], true).map_err(err)?;
        root.present().map_err(|e| err(e.into()))?;
    }
    Ok(buf)
}

fn primitive_points(p: &Primitive) -> Vec<Point> {
    match p {
        Primitive::Polygon { points } => points.clone(),
        Primitive::Link { from, to } | Primitive::Segment { from, to } => vec![*from, *to],
        Primitive::Marker { at } | Primitive::Label { at, .. } => vec![*at],
    }
}

/// The square, padded world window holding every frame and the obstacles
/// near the path.
fn extent(scene: &Scene) -> (f64, f64, f64, f64) {
    let pts = scene
        .frames
        .iter()
        .flat_map(|f| f.primitives.iter().flat_map(primitive_points))
        .chain(scene.trace.iter().copied())
        .chain(extent_points(&scene.obstacles, &scene.trace))
        .filter(|p| p[0].is_finite() && p[1].is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for [x, y] in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        return (-1.0, 1.0, -1.0, 1.0);
    }
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let half = ((x1 - x0).max(y1 - y0) / 2.0 * 1.15).max(0.1);
    (cx - half, cx + half, cy - half, cy + half)
}

/// Ranges around `x` and `y` with equal scales on a `px` plotting area.
fn equal_aspect(x: (f64, f64), y: (f64, f64), px: (u32, u32)) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (f64::from(px.0.max(1)), f64::from(px.1.max(1)));
    let scale = ((x.1 - x.0) / w).max((y.1 - y.0) / h);
    let (cx, cy) = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
    (
        (cx - scale * w / 2.0, cx + scale * w / 2.0),
        (cy - scale * h / 2.0, cy + scale * h / 2.0),
    )
}

const SCENE_MARGIN: u32 = 10;
const SCENE_CAPTION: u32 = 36;
const SCENE_X_LABELS: u32 = 40;
const SCENE_Y_LABELS: u32 = 55;

/// The frames `at` of `scene` (the last fully drawn, the others lighter);
/// `animated`: the title carries the time and the trace runs up to now.
fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    scene: &Scene,
    ext: (f64, f64, f64, f64),
    at: &[usize],
    animated: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let now = at.last().copied().unwrap_or(0);
    let title = if animated {
        format!("{}, t = {:.2} s", scene.title, scene.frames[now].t)
    } else {
        scene.title.clone()
    };
    let (w, h) = root.dim_in_pixel();
    let px = (
        w.saturating_sub(2 * SCENE_MARGIN + SCENE_Y_LABELS),
        h.saturating_sub(2 * SCENE_MARGIN + SCENE_X_LABELS + SCENE_CAPTION),
    );
    let (xr, yr) = equal_aspect((ext.0, ext.1), (ext.2, ext.3), px);
    let mut chart = ChartBuilder::on(root)
        .margin(SCENE_MARGIN)
        .caption(title, ("sans-serif", 18))
        .x_label_area_size(SCENE_X_LABELS)
        .y_label_area_size(SCENE_Y_LABELS)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    let (xspan, yspan) = (xr.1 - xr.0, yr.1 - yr.0);
    let xfmt = move |v: &f64| plain_label(*v, xspan);
    let yfmt = move |v: &f64| plain_label(*v, yspan);
    chart
        .configure_mesh()
        .label_style(("sans-serif", LABEL_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .light_line_style(BLACK.mix(0.06))
        .x_desc(scene.x_label.as_str())
        .y_desc(scene.y_label.as_str())
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .draw()?;
    let keyed = draw_scene_limits(&mut chart, scene, xr, yr)?;
    let pt = |p: &Point| (p[0], p[1]);
    if !scene.trace.is_empty() {
        let last = if animated { now } else { scene.trace.len() - 1 };
        chart.draw_series(LineSeries::new(
            scene.trace[..=last].iter().map(pt),
            TRACE.stroke_width(2),
        ))?;
    }
    let n = at.len();
    for (j, &k) in at.iter().enumerate() {
        let alpha = if j + 1 == n {
            1.0
        } else {
            0.15 + 0.5 * j as f64 / n.max(1) as f64
        };
        for p in &scene.frames[k].primitives {
            match p {
                Primitive::Polygon { points } if !points.is_empty() => {
                    let poly: Vec<(f64, f64)> = points.iter().map(pt).collect();
                    let mut closed = poly.clone();
                    closed.push(poly[0]);
                    chart
                        .draw_series(std::iter::once(Polygon::new(poly, BODY.mix(0.3 * alpha))))?;
                    chart.draw_series(LineSeries::new(closed, BODY.mix(alpha).stroke_width(2)))?;
                }
                Primitive::Polygon { .. } => {}
                Primitive::Link { from, to } => {
                    chart.draw_series(LineSeries::new(
                        [pt(from), pt(to)],
                        LINK.mix(alpha).stroke_width(4),
                    ))?;
                    chart.draw_series(std::iter::once(Circle::new(
                        pt(from),
                        4,
                        LINK.mix(alpha).filled(),
                    )))?;
                }
                Primitive::Segment { from, to } => {
                    chart.draw_series(LineSeries::new(
                        [pt(from), pt(to)],
                        LINK.mix(alpha).stroke_width(1),
                    ))?;
                }
                Primitive::Marker { at } => {
                    chart.draw_series(std::iter::once(Cross::new(
                        pt(at),
                        6,
                        MARKER.mix(alpha).stroke_width(2),
                    )))?;
                }
                Primitive::Label { at, text } => {
                    chart.draw_series(std::iter::once(Text::new(
                        text.clone(),
                        pt(at),
                        ("sans-serif", 14),
                    )))?;
                }
            }
        }
    }
    if keyed {
        let frac: Vec<(f64, f64)> = scene
            .trace
            .iter()
            .map(|p| ((p[0] - xr.0) / (xr.1 - xr.0), (p[1] - yr.0) / (yr.1 - yr.0)))
            .collect();
        let key_box = (
            170.0 / f64::from(px.0.max(1)),
            60.0 / f64::from(px.1.max(1)),
        );
        let all = [
            Corner::UpperRight,
            Corner::UpperLeft,
            Corner::LowerRight,
            Corner::LowerLeft,
        ];
        chart
            .configure_series_labels()
            .position(series_position(free_corner(&frac, key_box, &all)))
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .draw()?;
    }
    Ok(())
}

/// The plan's obstacles and bounds of `scene`, clipped to the view `x` ×
/// `y`, under the motion; returns whether they need a key.
fn draw_scene_limits<DB: DrawingBackend>(
    chart: &mut crate::limits::Chart<'_, DB>,
    scene: &Scene,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<bool, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let obstacles = crate::limits::draw_obstacles(chart, &scene.obstacles, 1.0, x, y)?;
    let bounds = crate::limits::draw_bounds(chart, &scene.bounds, 1.0, x, y)?;
    Ok(obstacles || bounds)
}

/// Plotters' position of a key in `corner`.
fn series_position(corner: Corner) -> SeriesLabelPosition {
    match corner {
        Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
        Corner::UpperRight => SeriesLabelPosition::UpperRight,
        Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
        Corner::LowerRight => SeriesLabelPosition::LowerRight,
    }
}

// ---------------------------------------------------------------------------
// Chaplygin sphere/top maneuvers.

/// Height of the title strip, and of the first row of panels (attitude,
/// ground track) [px]; the z(t) plot fills the rest.
const BALL_TITLE: u32 = 80;
const BALL_ROW: u32 = 460;
/// Colours of the body axes e1, e2, e3 and of z1, z2, z3.
const AXIS_COLORS: [RGBColor; 3] = [
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(31, 119, 180),
];
const START_COLOR: RGBColor = RGBColor(44, 160, 44);
const GOAL_COLOR: RGBColor = RGBColor(214, 39, 40);
const NOW_COLOR: RGBColor = RGBColor(31, 119, 180);
/// Chart margins and label areas of the panels [px].
const MARGIN: u32 = 8;
const X_LABELS: u32 = 34;
const Y_LABELS: u32 = 58;
const HEADER: u32 = 44;
/// Width of the key right of the z(t) plot [px].
const LEGEND_W: u32 = 64;

fn check_view(m: &ManeuverView) -> Result<(), VizError> {
    let n = m.t.len();
    if n == 0 {
        return Err(VizError::BadInput("the trajectory is empty".into()));
    }
    if m.z.len() != n || m.x.len() != n || m.axes.len() != n {
        return Err(VizError::BadInput(
            "the maneuver's samples do not fit together".into(),
        ));
    }
    if let Some(k) = m.frames.iter().find(|&&k| k >= n) {
        return Err(VizError::BadInput(format!(
            "frame {k} of a maneuver of {n} samples"
        )));
    }
    if m.frames.is_empty() {
        return Err(VizError::BadInput("the maneuver has no frames".into()));
    }
    Ok(())
}

/// Write a maneuver: a .gif with one frame per drawn sample, or an .svg
/// with the whole motion (axes at nine instants); the ground track shows
/// the view's obstacles and bounds under the path. Returns the frame count.
pub fn write_maneuver(path: &Path, m: &ManeuverView) -> Result<usize, VizError> {
    format_of(path, &[Format::Gif, Format::Svg])?;
    check_view(m)?;
    render(
        path,
        MANEUVER_SIZE,
        m.frames.len(),
        |root, k| draw_maneuver(root, m, &[m.frames[k]], true),
        |root| {
            let n = m.t.len();
            let picked: Vec<usize> = (0..9).map(|j| j * (n - 1) / 8).collect();
            draw_maneuver(root, m, &picked, false)
        },
    )?;
    Ok(m.frames.len())
}

/// The plotting area left in a `w × h` panel below its two-line header.
fn plotting_px(w: u32, h: u32) -> (u32, u32) {
    (
        w.saturating_sub(2 * MARGIN + Y_LABELS),
        h.saturating_sub(HEADER + 2 * MARGIN + X_LABELS),
    )
}

/// Two header lines at the top of `area`.
fn header<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, lines: [&str; 2]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    area.draw(&Text::new(lines[0], (12, 4), ("sans-serif", 17)))?;
    area.draw(&Text::new(lines[1], (12, 24), ("sans-serif", 14)))?;
    Ok(())
}

/// An angle [rad] with four significant digits, plain.
fn angle(v: f64) -> String {
    if v == 0.0 || v.abs() >= 1e-3 {
        format!("{v:.4}")
    } else {
        let d = (3.0 - v.abs().log10().floor()).clamp(4.0, 12.0) as usize;
        format!("{v:.d$}")
    }
}

fn norm3(v: &[f64; 3]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// One picture of maneuver `m`: the body axes at the samples `at` (the last
/// is "now"; the others are drawn lighter), the trails and curves up to now
/// (`so_far`) or over the whole motion.
fn draw_maneuver<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: &ManeuverView,
    at: &[usize],
    so_far: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let now = at.last().copied().unwrap_or(0);
    let t_end = m.t.last().copied().unwrap_or(0.0);
    root.fill(&WHITE)?;
    let (title, body) = root.split_vertically(BALL_TITLE);
    title.draw(&Text::new(m.title.as_str(), (12, 6), ("sans-serif", 19)))?;
    let time = if so_far {
        format!("t = {:.3} s of T = {t_end:.3} s", m.t[now])
    } else {
        format!(
            "the whole motion, t from 0 to T = {t_end:.3} s; body axes at 9 instants (light → dark)"
        )
    };
    title.draw(&Text::new(time, (12, 32), ("sans-serif", 17)))?;
    title.draw(&Text::new(
        m.subtitle.as_str(),
        (12, 56),
        ("sans-serif", 14),
    ))?;
    let (row, bottom) = body.split_vertically(BALL_ROW);
    let (left, right) = row.split_horizontally(MANEUVER_SIZE.0 / 2);
    draw_attitude(&left, m, at, so_far)?;
    draw_track(&right, m, now, so_far)?;
    draw_z(&bottom, m, now, so_far)?;
    Ok(())
}

fn draw_attitude<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: &ManeuverView,
    at: &[usize],
    so_far: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let now = at.last().copied().unwrap_or(0);
    let a = m.radius;
    header(
        area,
        [
            &format!("Attitude: top view of the ball (radius a = {a} m)"),
            "body axes R e1, R e2, R e3 drawn from the centre",
        ],
    )?;
    let (w, h) = area.dim_in_pixel();
    let inner = area.split_vertically(HEADER).1;
    let (xr, yr) = equal_aspect((-1.3 * a, 1.3 * a), (-1.3 * a, 1.3 * a), plotting_px(w, h));
    let mut chart = ChartBuilder::on(&inner)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    let (xspan, yspan) = (xr.1 - xr.0, yr.1 - yr.0);
    let xfmt = move |v: &f64| plain_label(*v, xspan);
    let yfmt = move |v: &f64| plain_label(*v, yspan);
    chart
        .configure_mesh()
        .label_style(("sans-serif", LABEL_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .disable_mesh()
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .x_desc("X [m] (ground frame)")
        .y_desc("Y [m]")
        .draw()?;
    // The ball's outline (its equator seen from above).
    let circle: Vec<(f64, f64)> = (0..=120)
        .map(|k| {
            let th = std::f64::consts::TAU * k as f64 / 120.0;
            (a * th.cos(), a * th.sin())
        })
        .collect();
    chart.draw_series(std::iter::once(Polygon::new(
        circle.clone(),
        RGBColor(235, 235, 235).filled(),
    )))?;
    chart.draw_series(LineSeries::new(circle, BLACK.stroke_width(2)))?;
    let tip = |v: &[f64; 3]| (a * v[0], a * v[1]);
    // The axes at t = 0, for reference.
    for v in &m.axes[0] {
        chart.draw_series(DashedLineSeries::new(
            [(0.0, 0.0), tip(v)],
            6,
            4,
            BLACK.mix(0.35).stroke_width(1),
        ))?;
    }
    // Trails of the three tips, up to now or over the whole motion.
    let last = if so_far { now } else { m.axes.len() - 1 };
    for (i, color) in AXIS_COLORS.iter().enumerate() {
        chart.draw_series(LineSeries::new(
            m.axes[..=last].iter().map(|ax| tip(&ax[i])),
            color.mix(0.55).stroke_width(1),
        ))?;
    }
    // The goal attitude's tips.
    if let Some(g) = &m.goal_axes {
        for (v, color) in g.iter().zip(AXIS_COLORS) {
            chart.draw_series(std::iter::once(Cross::new(
                tip(v),
                6,
                color.stroke_width(2),
            )))?;
        }
    }
    // The axes at the chosen instants; "now" (the last) fully drawn.
    for (j, &k) in at.iter().enumerate() {
        let is_now = j + 1 == at.len();
        let alpha = if is_now {
            1.0
        } else {
            0.2 + 0.5 * j as f64 / at.len() as f64
        };
        for (i, (v, color)) in m.axes[k].iter().zip(AXIS_COLORS).enumerate() {
            let style = color.mix(alpha).stroke_width(if is_now { 3 } else { 2 });
            let series = chart.draw_series(LineSeries::new([(0.0, 0.0), tip(v)], style))?;
            if is_now {
                series.label(format!("R e{}", i + 1)).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
                // Filled: the tip is above the equator (toward the viewer).
                // (On the equator, to rounding, counts as above.)
                let marker = if v[2] >= -1e-9 {
                    Circle::new(tip(v), 5, color.filled())
                } else {
                    Circle::new(tip(v), 5, color.stroke_width(2))
                };
                chart.draw_series(std::iter::once(marker))?;
            }
        }
    }
    // The upper-left corner lies outside the ball (the axes' tips stay
    // within radius a of the centre): the key covers nothing there.
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()?;
    let zn = norm3(&m.z[now]);
    let plot = chart.plotting_area().strip_coord_spec();
    let mag = m.magnification;
    let mag_text = if mag == 1.0 {
        "rotation to scale (×1)".to_string()
    } else {
        format!("rotation magnified ×{mag}")
    };
    corner_text(
        &plot,
        Corner::UpperRight,
        &[
            (mag_text.as_str(), 17),
            (&format!("drawn: R(0)·exp({mag}·z(t))"), 13),
        ],
    )?;
    corner_text(
        &plot,
        Corner::LowerLeft,
        &[
            (&format!("true |z| = {} rad", angle(zn)), 13),
            (&format!("drawn: {} rad", angle(mag * zn)), 13),
        ],
    )?;
    corner_text(
        &plot,
        Corner::LowerRight,
        &[
            ("● tip above the equator", 13),
            ("○ tip below", 13),
            ("dashed: t = 0;  ×: goal", 13),
        ],
    )?;
    Ok(())
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Corner {
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
}

/// Lines of text (with their font sizes) in a corner of `area`.
fn corner_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    corner: Corner,
    lines: &[(&str, u32)],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (w, h) = area.dim_in_pixel();
    let pad = 6i32;
    let total: i32 = lines.iter().map(|(_, size)| *size as i32 + 4).sum();
    let mut y = match corner {
        Corner::UpperLeft | Corner::UpperRight => pad,
        Corner::LowerLeft | Corner::LowerRight => h as i32 - pad - total,
    };
    for (text, size) in lines {
        let font = TextStyle::from(("sans-serif", *size).into_font());
        let (tw, _) = area.estimate_text_size(text, &font)?;
        let x = match corner {
            Corner::UpperLeft | Corner::LowerLeft => pad,
            Corner::UpperRight | Corner::LowerRight => w as i32 - pad - tw as i32,
        };
        area.draw(&Text::new(*text, (x, y), font))?;
        y += *size as i32 + 4;
    }
    Ok(())
}

/// How many of `points` (fractions of the plotting area, 0..1 from the
/// lower left) fall in a box of size `(bw, bh)` (fractions) at `corner`.
fn crowding(points: &[(f64, f64)], corner: Corner, (bw, bh): (f64, f64)) -> usize {
    points
        .iter()
        .filter(|(u, v)| {
            let in_x = match corner {
                Corner::UpperLeft | Corner::LowerLeft => *u <= bw,
                Corner::UpperRight | Corner::LowerRight => *u >= 1.0 - bw,
            };
            let in_y = match corner {
                Corner::UpperLeft | Corner::UpperRight => *v >= 1.0 - bh,
                Corner::LowerLeft | Corner::LowerRight => *v <= bh,
            };
            in_x && in_y
        })
        .count()
}

/// The corner (in the order given) with the fewest of `points` under a box
/// of size `size` (fractions of the plotting area).
fn free_corner(points: &[(f64, f64)], size: (f64, f64), order: &[Corner]) -> Corner {
    order
        .iter()
        .copied()
        .min_by_key(|c| crowding(points, *c, size))
        .unwrap_or(Corner::UpperLeft)
}

fn draw_track<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: &ManeuverView,
    now: usize,
    so_far: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let to_mm = |p: &[f64; 2]| (p[0] * 1e3, p[1] * 1e3);
    let x_mm: Vec<(f64, f64)> = m.x.iter().map(to_mm).collect();
    let goal_mm = m.goal.as_ref().map(|g| to_mm(&g.x));
    // Obstacles near the path are shown whole.
    let whole_mm: Vec<(f64, f64)> = extent_points(&m.obstacles, &m.x)
        .iter()
        .map(to_mm)
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in x_mm.iter().chain(goal_mm.as_ref()).chain(&whole_mm) {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    // Padded; at least ±1 µm, so that a ball that stays put is still drawn.
    let half_mm = ((x1 - x0).max(y1 - y0) / 2.0 * 1.15).max(1e-3);
    // Millimetres, or micrometres for motions under a millimetre.
    let (unit, per_mm) = if half_mm >= 1.0 {
        ("mm", 1.0)
    } else {
        ("µm", 1e3)
    };
    let half = half_mm * per_mm;
    let (cx, cy) = ((x0 + x1) / 2.0 * per_mm, (y0 + y1) / 2.0 * per_mm);
    let pt = |p: &(f64, f64)| (p.0 * per_mm, p.1 * per_mm);
    let path: Vec<(f64, f64)> = x_mm.iter().map(pt).collect();
    let start = path[0];
    let travel = path
        .iter()
        .map(|p| (p.0 - start.0).hypot(p.1 - start.1))
        .fold(0.0, f64::max);
    header(
        area,
        [
            &format!("Contact point x(t) on the ground [{unit}], own scale"),
            &format!(
                "(the ball, {} mm across, is not drawn to this scale)",
                2e3 * m.radius
            ),
        ],
    )?;
    let (w, h) = area.dim_in_pixel();
    let inner = area.split_vertically(HEADER).1;
    let px = plotting_px(w, h);
    // The key goes to a corner the path leaves free (judged on the whole
    // path, so that it stays put during the animation); where every corner
    // is crowded, the window grows away from the least crowded one until
    // the key fits there.
    let (pw, ph) = (f64::from(px.0.max(1)), f64::from(px.1.max(1)));
    let limits_drawn = [!m.obstacles.is_empty(), !m.bounds.is_empty()];
    let entries = 4.0
        + f64::from(u8::from(goal_mm.is_some()))
        + limits_drawn
            .iter()
            .map(|b| f64::from(u8::from(*b)))
            .sum::<f64>();
    let key_box = (150.0 / pw, (entries * 19.0 + 16.0) / ph);
    let all = [
        Corner::UpperLeft,
        Corner::UpperRight,
        Corner::LowerRight,
        Corner::LowerLeft,
    ];
    let mut points: Vec<(f64, f64)> = x_mm.iter().map(pt).collect();
    points.extend(goal_mm.map(|g| pt(&g)));
    points.extend(whole_mm.iter().map(pt));
    let fractions = |xr: (f64, f64), yr: (f64, f64)| -> Vec<(f64, f64)> {
        points
            .iter()
            .map(|p| ((p.0 - xr.0) / (xr.1 - xr.0), (p.1 - yr.0) / (yr.1 - yr.0)))
            .collect()
    };
    let (mut cx, mut cy, mut half) = (cx, cy, half);
    let (mut xr, mut yr) = equal_aspect((cx - half, cx + half), (cy - half, cy + half), px);
    let mut key_corner = Corner::UpperLeft;
    for _ in 0..6 {
        let frac = fractions(xr, yr);
        key_corner = free_corner(&frac, key_box, &all);
        if crowding(&frac, key_corner, key_box) == 0 {
            break;
        }
        let (kw, kh) = (key_box.0 * (xr.1 - xr.0), key_box.1 * (yr.1 - yr.0));
        let (sx, sy) = match key_corner {
            Corner::UpperLeft => (-1.0, 1.0),
            Corner::UpperRight => (1.0, 1.0),
            Corner::LowerLeft => (-1.0, -1.0),
            Corner::LowerRight => (1.0, -1.0),
        };
        cx += sx * kw / 2.0;
        cy += sy * kh / 2.0;
        half += kw.max(kh) / 2.0;
        (xr, yr) = equal_aspect((cx - half, cx + half), (cy - half, cy + half), px);
    }
    let frac = fractions(xr, yr);
    let mut chart = ChartBuilder::on(&inner)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    // About six ticks on the shorter axis.
    let step = nice_step((xr.1 - xr.0).min(yr.1 - yr.0) / 6.0);
    let fmt = |v: &f64| tick_label(*v, step);
    chart
        .configure_mesh()
        .label_style(("sans-serif", LABEL_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .light_line_style(BLACK.mix(0.06))
        .x_labels(((xr.1 - xr.0) / step).round() as usize + 1)
        .y_labels(((yr.1 - yr.0) / step).round() as usize + 1)
        .x_label_formatter(&fmt)
        .y_label_formatter(&fmt)
        .x_desc(format!("x1 [{unit}]"))
        .y_desc(format!("x2 [{unit}]"))
        .draw()?;
    // m → the unit drawn.
    let scale = 1e3 * per_mm;
    crate::limits::draw_obstacles(&mut chart, &m.obstacles, scale, xr, yr)?;
    crate::limits::draw_bounds(&mut chart, &m.bounds, scale, xr, yr)?;
    chart
        .draw_series(DashedLineSeries::new(
            path.iter().copied(),
            5,
            4,
            BLACK.mix(0.45).stroke_width(1),
        ))?
        .label("the whole path")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.45)));
    let last = if so_far { now } else { path.len() - 1 };
    chart
        .draw_series(LineSeries::new(
            path[..=last].iter().copied(),
            NOW_COLOR.stroke_width(2),
        ))?
        .label(if so_far { "path so far" } else { "path" })
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], NOW_COLOR.stroke_width(2)));
    chart
        .draw_series(std::iter::once(Circle::new(
            start,
            9,
            START_COLOR.stroke_width(3),
        )))?
        .label("start x(0)")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, START_COLOR.stroke_width(2)));
    if let Some(xf) = &goal_mm {
        chart
            .draw_series(std::iter::once(Cross::new(
                pt(xf),
                7,
                GOAL_COLOR.stroke_width(3),
            )))?
            .label("goal xf")
            .legend(|(x, y)| Cross::new((x + 10, y), 5, GOAL_COLOR.stroke_width(2)));
    }
    chart
        .draw_series(std::iter::once(Circle::new(
            path[now],
            5,
            NOW_COLOR.filled(),
        )))?
        .label(if so_far { "now" } else { "end x(T)" })
        .legend(|(x, y)| Circle::new((x + 10, y), 5, NOW_COLOR.filled()));
    // The travel note goes to the freest remaining corner.
    chart
        .configure_series_labels()
        .position(series_position(key_corner))
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()?;
    let plot = chart.plotting_area().strip_coord_spec();
    let travel_text = format!(
        "largest |x(t) − x(0)| = {} {unit}",
        plain_label(travel, travel.abs().max(1e-300) * 1e2)
    );
    let rest: Vec<Corner> = [
        Corner::LowerLeft,
        Corner::LowerRight,
        Corner::UpperRight,
        Corner::UpperLeft,
    ]
    .into_iter()
    .filter(|c| *c != key_corner)
    .collect();
    let note_corner = free_corner(&frac, (260.0 / pw, 24.0 / ph), &rest);
    corner_text(&plot, note_corner, &[(travel_text.as_str(), 13)])?;
    Ok(())
}

fn draw_z<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: &ManeuverView,
    now: usize,
    so_far: bool,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let t_end = m.t.last().copied().unwrap_or(0.0).max(f64::MIN_POSITIVE);
    let goal_values = m.goal.iter().flat_map(|g| g.z);
    let (lo, hi) =
        m.z.iter()
            .flatten()
            .copied()
            .chain(goal_values)
            .map(|v| v * 1e3)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
    let pad = ((hi - lo) * 0.08).max(1e-6);
    let ystep = nice_step((hi - lo + 2.0 * pad) / 6.0);
    let yfmt = |v: &f64| tick_label(*v, ystep);
    let tstep = nice_step(t_end / 10.0);
    let tfmt = |v: &f64| tick_label(*v, tstep);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .caption(
            "z(t) = log(R(0)^T R(t)) in mrad, true scale (not magnified); dashed at the right: the goal zf",
            ("sans-serif", 15),
        )
        .margin_right(MARGIN + LEGEND_W)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .label_style(("sans-serif", LABEL_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .light_line_style(BLACK.mix(0.06))
        .y_labels(((hi - lo + 2.0 * pad) / ystep).round() as usize + 1)
        .y_label_formatter(&yfmt)
        .x_labels((t_end / tstep).round() as usize + 1)
        .x_label_formatter(&tfmt)
        .x_desc("t [s]")
        .y_desc("z [mrad]")
        .draw()?;
    let last = if so_far { now } else { m.t.len() - 1 };
    for (i, color) in AXIS_COLORS.iter().copied().enumerate() {
        let curve = |r: std::ops::RangeInclusive<usize>| {
            r.map(|k| (m.t[k], m.z[k][i] * 1e3)).collect::<Vec<_>>()
        };
        chart.draw_series(LineSeries::new(
            curve(0..=m.t.len() - 1),
            color.mix(0.25).stroke_width(1),
        ))?;
        chart.draw_series(LineSeries::new(curve(0..=last), color.stroke_width(2)))?;
        if let Some(g) = &m.goal {
            let g = g.z[i] * 1e3;
            let dashes = (0..4).map(|k| {
                let a = t_end * (0.92 + 0.02 * k as f64);
                PathElement::new(vec![(a, g), (a + 0.012 * t_end, g)], color.stroke_width(3))
            });
            chart.draw_series(dashes)?;
        }
    }
    if so_far {
        let tn = m.t[now];
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(tn, lo - pad), (tn, hi + pad)],
            BLACK.mix(0.6).stroke_width(1),
        )))?;
    }
    // The key, right of the plot.
    let (w, _) = area.dim_in_pixel();
    let x = (w - MARGIN - LEGEND_W) as i32 + 8;
    for (i, color) in AXIS_COLORS.iter().enumerate() {
        let y = 40 + 22 * i as i32;
        area.draw(&PathElement::new(
            vec![(x, y), (x + 18, y)],
            color.stroke_width(3),
        ))?;
        area.draw(&Text::new(
            format!("z{}", i + 1),
            (x + 24, y - 8),
            ("sans-serif", 15),
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonholonomic_models::scene::Frame;

    fn scene(with_links: bool) -> Scene {
        let frames = (0..3)
            .map(|k| {
                let a = k as f64 * 0.3;
                let mut primitives = vec![Primitive::Polygon {
                    points: vec![[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]],
                }];
                if with_links {
                    primitives.push(Primitive::Link {
                        from: [0.0, 0.0],
                        to: [0.6 * a.cos(), 0.6 * a.sin()],
                    });
                    primitives.push(Primitive::Link {
                        from: [0.6 * a.cos(), 0.6 * a.sin()],
                        to: [0.6 * a.cos() - 0.5, 0.6 * a.sin() + 0.3],
                    });
                }
                Frame {
                    t: k as f64,
                    primitives,
                }
            })
            .collect();
        Scene {
            title: "test".into(),
            x_label: "x [m]".into(),
            y_label: "y [m]".into(),
            frames,
            trace: vec![[0.6, 0.0], [0.57, 0.18], [0.5, 0.34]],
            trace_label: None,
            obstacles: Vec::new(),
            bounds: Vec::new(),
        }
    }

    fn dark(buf: &[u8]) -> usize {
        buf.chunks(3)
            .filter(|p| p.iter().all(|c| (25..=40).contains(c)))
            .count()
    }

    #[test]
    fn a_rendered_frame_has_the_pixels_of_its_links() {
        let size = (400, 400);
        let with = render_scene_frame(&scene(true), 2, size).expect("frame");
        let without = render_scene_frame(&scene(false), 2, size).expect("frame");
        assert_eq!(with.len(), 400 * 400 * 3);
        // The links (colour 30, 30, 30, 4 px wide, about 1.1 m ≈ 200 px long).
        let (a, b) = (dark(&with), dark(&without));
        assert!(a > b + 400, "{a} link pixels against {b}");
        assert!(render_scene_frame(&scene(true), 3, size).is_err());
        assert!(render_scene_frame(&scene(true), 0, (0, 10)).is_err());
    }

    #[test]
    fn scenes_become_gifs_and_svgs() {
        let dir = std::env::temp_dir().join(format!("nh-viz-anim-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        assert_eq!(
            write_scene(&dir.join("a.gif"), &scene(true)).expect("gif"),
            3
        );
        write_scene(&dir.join("a.svg"), &scene(true)).expect("svg");
        let svg = std::fs::read_to_string(dir.join("a.svg")).expect("svg");
        assert!(svg.contains("<polygon") && svg.contains("x [m]"));
        assert!(write_scene(&dir.join("a.png"), &scene(true)).is_err());
        let empty = Scene {
            frames: vec![],
            trace: vec![],
            ..scene(true)
        };
        assert!(write_scene(&dir.join("b.gif"), &empty).is_err());
    }

    fn disc(c: Point, r: f64) -> nonholonomic_models::scene::Obstacle {
        let ring = (0..48)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 48.0;
                [c[0] + r * a.cos(), c[1] + r * a.sin()]
            })
            .collect();
        nonholonomic_models::scene::Obstacle {
            name: "disc".into(),
            text: "h".into(),
            polygons: vec![ring],
            window: [
                c[0] - 4.0 * r,
                c[0] + 4.0 * r,
                c[1] - 4.0 * r,
                c[1] + 4.0 * r,
            ],
        }
    }

    fn obstacle_pixels(buf: &[u8]) -> usize {
        let f = crate::limits::OBSTACLE_FILL;
        buf.chunks(3)
            .filter(|p| p[0] == f.0 && p[1] == f.1 && p[2] == f.2)
            .count()
    }

    #[test]
    fn obstacles_are_drawn_in_every_frame_and_keyed_in_the_svg() {
        let dir = std::env::temp_dir().join(format!("nh-viz-obstacles-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let with = Scene {
            obstacles: vec![disc([0.9, 0.2], 0.15)],
            ..scene(false)
        };
        let size = (300, 300);
        for k in 0..3 {
            let n = obstacle_pixels(&render_scene_frame(&with, k, size).expect("frame"));
            assert!(n > 200, "frame {k}: {n} obstacle pixels");
        }
        assert_eq!(
            obstacle_pixels(&render_scene_frame(&scene(false), 0, size).expect("frame")),
            0
        );
        write_scene(&dir.join("o.svg"), &with).expect("svg");
        let texts = crate::svg_texts(&std::fs::read_to_string(dir.join("o.svg")).expect("svg"));
        assert!(
            texts.iter().any(|t| t == "obstacle (h &lt; 0)"),
            "{texts:?}"
        );
        // The disc (x up to 1.05) is whole and near the path: in the view.
        assert!(extent(&with).1 >= 1.05, "{:?}", extent(&with));
        assert!(extent(&scene(false)).1 < 1.0, "{:?}", extent(&scene(false)));
    }

    #[test]
    fn keys_go_to_a_free_corner() {
        // A path along the top edge: the key goes down.
        let pts: Vec<(f64, f64)> = (0..50).map(|k| (k as f64 / 49.0, 0.95)).collect();
        let all = [
            Corner::UpperLeft,
            Corner::UpperRight,
            Corner::LowerRight,
            Corner::LowerLeft,
        ];
        let c = free_corner(&pts, (0.3, 0.3), &all);
        assert!(matches!(c, Corner::LowerRight | Corner::LowerLeft), "{c:?}");
    }
}
