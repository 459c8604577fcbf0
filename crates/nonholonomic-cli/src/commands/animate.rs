//! `nonholonomic animate`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use nonholonomic::plan::{self, Method, PlannerOptions};
use nonholonomic::sim::{self, IntegratorOptions, Trajectory};
use nonholonomic_models::SrcManipulator;
use nonholonomic_models::chaplygin::exact::{ExactOptions, plan_exact, torque_basis};
use nonholonomic_models::chaplygin::perturbation::{
    maneuver_result, plan_perturbative, simulate_plan,
};
use nonholonomic_models::chaplygin::{ChaplyginRobot, POS, rotation};
use nonholonomic_models::registry::{self, Model};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::legacy::{self as chaplygin, check_state, parametrization, resolve_model};
use crate::Outcome;
use crate::args::{AnimateArgs, MethodArg};
use crate::input;
use crate::plot::{Format, format, register_font};

/// Side of the drawn base square [m] (the paper gives no base size).
const BASE_SIDE: f64 = 0.4;
/// Link 2 length l₂ of the paper [m], used only for drawing.
const L2: f64 = 0.6;
const FRAME: (u32, u32) = (640, 640);

/// Points of one frame: polygons (closed), segments, the trace so far.
struct Scene {
    polygons: Vec<Vec<(f64, f64)>>,
    segments: Vec<((f64, f64), (f64, f64))>,
    trace: Vec<(f64, f64)>,
}

fn e(a: f64) -> (f64, f64) {
    (a.cos(), a.sin())
}

/// The SRC manipulator in the barycentric frame (the centre of mass of the
/// base M, link 1 m₁ at d₁ and link 2 m₂ at l₁ + d₂ stays at the origin).
fn src_scene(m: &SrcManipulator, q: &[f64]) -> (Scene, (f64, f64)) {
    let p = &m.params;
    let (phi, varphi, psi) = (q[2], q[2] + q[0], q[2] + q[0] + q[1]);
    let (e1, e2) = (e(varphi), e(psi));
    let total = p.base_mass + p.m1 + p.m2;
    let r0 = (
        -(p.m1 * p.d1 * e1.0 + p.m2 * (p.l1 * e1.0 + p.d2 * e2.0)) / total,
        -(p.m1 * p.d1 * e1.1 + p.m2 * (p.l1 * e1.1 + p.d2 * e2.1)) / total,
    );
    let j2 = (r0.0 + p.l1 * e1.0, r0.1 + p.l1 * e1.1);
    let ee = (j2.0 + L2 * e2.0, j2.1 + L2 * e2.1);
    let h = BASE_SIDE / 2.0;
    let (c, s) = (phi.cos(), phi.sin());
    let square = [(-h, -h), (h, -h), (h, h), (-h, h)]
        .iter()
        .map(|(x, y)| (r0.0 + c * x - s * y, r0.1 + s * x + c * y))
        .collect();
    (
        Scene {
            polygons: vec![square],
            segments: vec![(r0, j2), (j2, ee)],
            trace: vec![],
        },
        ee,
    )
}

/// A planar robot at (x, y, θ): a triangle pointing along θ.
fn planar_scene(q: &[f64], size: f64) -> (Scene, (f64, f64)) {
    let (x, y) = (q[0], q[1]);
    let th = if q.len() > 2 { q[2] } else { 0.0 };
    let tri = [(1.0, 0.0), (-0.6, 0.5), (-0.6, -0.5)]
        .iter()
        .map(|(a, b)| {
            (
                x + size * (a * th.cos() - b * th.sin()),
                y + size * (a * th.sin() + b * th.cos()),
            )
        })
        .collect();
    (
        Scene {
            polygons: vec![tri],
            segments: vec![],
            trace: vec![],
        },
        (x, y),
    )
}

fn scenes(model: &Model, traj: &Trajectory) -> Vec<Scene> {
    let mut trace = Vec::new();
    let (lo, hi) = traj
        .q
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q[0].min(q[1])), b.max(q[0].max(q[1])))
        });
    let size = ((hi - lo) * 0.06).max(0.05);
    traj.q
        .iter()
        .map(|q| {
            let (mut scene, tip) = match model {
                Model::Src(m) => src_scene(m, q),
                _ => planar_scene(q, size),
            };
            trace.push(tip);
            scene.trace = trace.clone();
            scene
        })
        .collect()
}

fn extent(scenes: &[Scene]) -> (f64, f64, f64, f64) {
    let pts = scenes.iter().flat_map(|s| {
        s.polygons
            .iter()
            .flatten()
            .copied()
            .chain(s.segments.iter().flat_map(|(a, b)| [*a, *b]))
            .chain(s.trace.iter().copied())
    });
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    // Square, padded axes.
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let half = ((x1 - x0).max(y1 - y0) / 2.0 * 1.15).max(0.1);
    (cx - half, cx + half, cy - half, cy + half)
}

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    ext: (f64, f64, f64, f64),
    scenes: &[&Scene],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .margin(10)
        .caption(title, ("sans-serif", 18))
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(ext.0..ext.1, ext.2..ext.3)?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .draw()?;
    let n = scenes.len();
    for (k, s) in scenes.iter().enumerate() {
        let alpha = if k + 1 == n {
            1.0
        } else {
            0.15 + 0.5 * k as f64 / n.max(1) as f64
        };
        if k + 1 == n {
            chart.draw_series(LineSeries::new(
                s.trace.iter().copied(),
                RGBColor(214, 39, 40).stroke_width(2),
            ))?;
        }
        for poly in &s.polygons {
            let mut closed = poly.clone();
            closed.push(poly[0]);
            chart.draw_series(std::iter::once(Polygon::new(
                poly.clone(),
                RGBColor(31, 119, 180).mix(0.3 * alpha),
            )))?;
            chart.draw_series(LineSeries::new(
                closed,
                RGBColor(31, 119, 180).mix(alpha).stroke_width(2),
            ))?;
        }
        for (a, b) in &s.segments {
            chart.draw_series(LineSeries::new([*a, *b], BLACK.mix(alpha).stroke_width(4)))?;
            chart.draw_series(std::iter::once(Circle::new(
                *a,
                4,
                BLACK.mix(alpha).filled(),
            )))?;
        }
    }
    // The barycentre (fixed, the origin of the frame) for the manipulator.
    Ok(())
}

pub fn run(a: &AnimateArgs) -> Result<Outcome> {
    format(&a.output, &[Format::Gif, Format::Svg])?;
    if a.frames < 2 {
        bail!("--frames must be at least 2");
    }
    if chaplygin::is_chaplygin(a.model.model.as_deref()) {
        return run_chaplygin(a);
    }
    chaplygin::reject_maneuver_args(&a.maneuver)?;
    if a.method.is_some() {
        bail!(
            "--method is an option of the Chaplygin models (--model chaplygin-sphere|chaplygin-top)"
        );
    }
    let bt = match &a.task {
        Some(t) => registry::builtin_task(t)?,
        None => {
            let name = a.model.model.as_deref().unwrap_or("src-manipulator");
            registry::build(name, &[])?;
            registry::default_task(name)
                .with_context(|| format!("model '{name}' has no default task; give --task"))?
        }
    };
    if let Some(m) = &a.model.model
        && *m != bt.model
    {
        bail!(
            "task {} is posed on model '{}', not '{m}'",
            bt.task.name,
            bt.model
        );
    }
    let resolved = resolve_model(&bt.model, &bt.params, &a.model.params)?;
    let opts = IntegratorOptions::default();
    let (param, lambda, start, label) = match &a.control {
        Some(path) => {
            let c = crate::control::read(path)?;
            let param = parametrization(c.spec, c.horizon, &resolved.model)?;
            let start = match &a.start {
                Some(t) => input::vector("--start", t)?,
                None => bt.task.start.clone(),
            };
            check_state("--start", &start, &resolved.model)?;
            let lambda = c.coefficients.concat();
            if lambda.len() != param.n_params() {
                bail!(
                    "the control has {} coefficients but the model needs {}",
                    lambda.len(),
                    param.n_params()
                );
            }
            (param, lambda, start, "given control".to_string())
        }
        None => {
            let spec = nonholonomic::param::BasisSpec::Fourier { harmonics: 2 };
            let param = parametrization(spec, bt.task.horizon, &resolved.model)?;
            let r = plan::plan(
                &resolved.model,
                &bt.task,
                &param,
                &PlannerOptions::default(),
            )?;
            (
                param,
                r.lambda,
                bt.task.start.clone(),
                format!("task {} ({:?})", bt.task.name, r.status),
            )
        }
    };
    let traj = sim::simulate(
        &resolved.model,
        &param,
        &lambda,
        &start,
        a.frames - 1,
        &opts,
    )
    .context("cannot simulate the control")?;
    let title = format!("{} — {label}", resolved.name);
    let frames = write_animation(&resolved.model, &traj, &title, &a.output)?;
    println!("wrote {frames} frames of {title} to {}", a.output.display());
    Ok(Outcome::Success)
}

/// Write an animation of `n` frames to `path`: a .gif gets `frame(root, k)`
/// for k = 0..n (one GIF frame each, `delay_ms` apart), an .svg gets one
/// picture, `still(root)`.
fn render(
    path: &Path,
    size: (u32, u32),
    delay_ms: u32,
    n: usize,
    mut frame: impl FnMut(&DrawingArea<BitMapBackend<'_>, Shift>, usize) -> DrawResult,
    still: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult,
) -> Result<()> {
    let fmt = format(path, &[Format::Gif, Format::Svg])?;
    register_font();
    let err = |e: String| anyhow::anyhow!("cannot draw '{}': {e}", path.display());
    match fmt {
        Format::Gif => {
            let root = BitMapBackend::gif(path, size, delay_ms)
                .map_err(|e| err(e.to_string()))?
                .into_drawing_area();
            for k in 0..n {
                frame(&root, k).map_err(|e| err(e.to_string()))?;
                root.present().map_err(|e| err(e.to_string()))?;
            }
        }
        _ => {
            let root = SVGBackend::new(path, size).into_drawing_area();
            still(&root).map_err(|e| err(e.to_string()))?;
            root.present().map_err(|e| err(e.to_string()))?;
        }
    }
    Ok(())
}

/// Draw the motion `traj` of `model` into `path` (.gif: one frame per sample;
/// .svg: a stroboscopic picture); returns the number of frames.
pub fn write_animation(
    model: &Model,
    traj: &Trajectory,
    title: &str,
    path: &Path,
) -> Result<usize> {
    format(path, &[Format::Gif, Format::Svg])?;
    if let Model::Chaplygin(robot) = model {
        let start = traj
            .q
            .first()
            .map(|q| [q[0], q[1], q[2], q[3]])
            .context("the trajectory is empty")?;
        let m = ManeuverView::new(
            robot,
            traj,
            start,
            None,
            1,
            title.to_string(),
            String::new(),
        );
        return write_maneuver(&m, path);
    }
    let all = scenes(model, traj);
    let ext = extent(&all);
    render(
        path,
        FRAME,
        50,
        all.len(),
        |root, k| {
            let t = traj.t[k];
            draw_frame(root, &format!("{title}, t = {t:.2} s"), ext, &[&all[k]])
        },
        |root| {
            let step = (all.len() / 8).max(1);
            let picked: Vec<&Scene> = all.iter().step_by(step).chain(all.last()).collect();
            draw_frame(root, title, ext, &picked)
        },
    )?;
    Ok(all.len())
}

// ---------------------------------------------------------------------------
// Chaplygin sphere/top maneuvers.

/// Size of a Chaplygin frame [px].
const BALL_FRAME: (u32, u32) = (1000, 780);
/// Height of the title strip, and of the first row of panels (attitude,
/// ground track) [px]; the z(t) plot fills the rest.
const BALL_TITLE: u32 = 80;
const BALL_ROW: u32 = 460;
/// At least this many trajectory intervals are simulated, so that trails
/// and curves are smooth whatever the number of frames.
const FINE_INTERVALS: usize = 480;
/// The magnification of the rotation is the largest of 1, 2, 5, 10, ...
/// that keeps the drawn rotation angle M·|z(t)| at most this [rad].
const DRAWN_ANGLE: f64 = 1.0;
/// Colours of the body axes e1, e2, e3 and of z1, z2, z3.
const AXIS_COLORS: [RGBColor; 3] = [
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(31, 119, 180),
];
const START_COLOR: RGBColor = RGBColor(44, 160, 44);
const GOAL_COLOR: RGBColor = RGBColor(214, 39, 40);
const NOW_COLOR: RGBColor = RGBColor(31, 119, 180);

/// `animate --model chaplygin-*`: plan the maneuver (perturbative plan by
/// default, or exact planning on the full dynamics) and draw it.
fn run_chaplygin(a: &AnimateArgs) -> Result<Outcome> {
    if a.task.is_some() || a.control.is_some() || a.start.is_some() {
        bail!(
            "the Chaplygin models animate a maneuver from rest: give --zf and --xf (not --task/--control/--start)"
        );
    }
    let name = a.model.model.clone().unwrap_or_default();
    let resolved = resolve_model(&name, &[], &a.model.params)?;
    let robot = chaplygin::robot(&resolved)?;
    let mopts = chaplygin::maneuver(&a.maneuver, robot)?;
    let integ = chaplygin::integrator(1e-12)?;
    let method = a.method.unwrap_or(MethodArg::Perturbation);
    if !(robot.has_rotors() && robot.actuators() == 3) {
        bail!(
            "animate takes the maneuver's horizon from the perturbative plan, which needs three rotors (this model has {} actuators)",
            robot.actuators()
        );
    }
    if method == MethodArg::Perturbation && a.maneuver.initial.is_some() {
        bail!("--initial is an option of --method jacobian");
    }
    let intervals = a.frames - 1;
    let step = FINE_INTERVALS.div_ceil(intervals);
    let p = plan_perturbative(robot, &mopts)?;
    let (tr, label, outcome) = match method {
        MethodArg::Perturbation => {
            let tr = simulate_plan(robot, &p, &mopts.start, intervals * step, &integ)?;
            (
                tr,
                "perturbative plan (Sec. 6), simulated on the full dynamics".to_string(),
                Outcome::Success,
            )
        }
        MethodArg::Jacobian | MethodArg::Pinv | MethodArg::Damped => {
            // The defaults of `plan --method jacobian`.
            let mut opts = ExactOptions::new(robot, mopts.zf, mopts.xf, p.horizon);
            opts.start = mopts.start;
            opts.initial = chaplygin::initial_from(a.maneuver.initial);
            if method == MethodArg::Damped {
                opts.planner.method = Method::Damped;
            }
            let harmonics = opts.harmonics;
            let warm = Some(&p);
            let ex = plan_exact(robot, &opts, warm)?;
            let param = torque_basis(robot, p.horizon, harmonics)?;
            let mut q0 = robot.rest_state(&[0.0; 3], &[0.0; 2]);
            q0[..4].copy_from_slice(&mopts.start);
            let tr = sim::simulate(
                robot,
                &param,
                &ex.report.lambda,
                &q0,
                intervals * step,
                &integ.tightened(1e-2),
            )
            .context("re-simulating the plan failed")?;
            let status = ex.report.status;
            (
                tr,
                format!("exact plan ({status:?}, Jacobian pseudoinverse, {harmonics} harmonics)"),
                if status.is_success() {
                    Outcome::Success
                } else {
                    Outcome::NotConverged
                },
            )
        }
    };
    let r = maneuver_result(robot, &tr, &mopts.start, &mopts.zf, &mopts.xf, &tr.u);
    let params: Vec<String> = resolved
        .params
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let title = format!(
        "{name}{} — {label}",
        if params.is_empty() {
            String::new()
        } else {
            format!(" ({})", params.join(", "))
        }
    );
    let goal_line = format!(
        "maneuver from rest: zf = ({}, {}, {}) rad, xf = ({}, {}) m; reached |(z, x)(T) − (zf, xf)| = {:.2e}",
        mopts.zf[0], mopts.zf[1], mopts.zf[2], mopts.xf[0], mopts.xf[1], r.configuration_error
    );
    let view = ManeuverView::new(
        robot,
        &tr,
        mopts.start,
        Some((mopts.zf, mopts.xf)),
        step,
        title.clone(),
        goal_line,
    );
    let frames = write_maneuver(&view, &a.output)?;
    let what = if format(&a.output, &[Format::Gif]).is_ok() {
        format!("{frames} frames")
    } else {
        "one picture of the whole motion".to_string()
    };
    println!(
        "wrote {what} of {title} to {} (rotation drawn magnified ×{}; end error {:.2e})",
        a.output.display(),
        view.mag,
        r.configuration_error
    );
    Ok(outcome)
}

/// A Chaplygin trajectory prepared for drawing.
struct ManeuverView {
    t: Vec<f64>,
    /// z(t) = log(R(0)ᵀ R(t)) [rad].
    z: Vec<[f64; 3]>,
    /// Contact point x(t) [mm].
    x: Vec<(f64, f64)>,
    /// The goal (zf [rad], xf [mm]) of a planned maneuver.
    goal: Option<([f64; 3], (f64, f64))>,
    /// Radius a of the ball [m].
    radius: f64,
    /// Magnification M of the drawn rotation: the axes drawn are those of
    /// R(0) exp(M ẑ(t)).
    mag: f64,
    /// The drawn body axes (R(0) exp(M ẑ) eᵢ, unit vectors, spatial frame)
    /// at each sample, and at the goal.
    axes: Vec<[[f64; 3]; 3]>,
    goal_axes: Option<[[f64; 3]; 3]>,
    /// The samples drawn as frames.
    frames: Vec<usize>,
    title: String,
    subtitle: String,
}

/// The body axes R eᵢ (the columns of R) of the attitude exp(ẑ) after `start`.
fn drawn_axes(start: &[f64; 4], z: &[f64; 3], mag: f64) -> [[f64; 3]; 3] {
    let q = rotation::quat_mul(start, &rotation::quat_exp(&z.map(|v| v * mag)));
    let r = rotation::quat_to_matrix(&q);
    [0, 1, 2].map(|i| [r[0][i], r[1][i], r[2][i]])
}

/// The largest of 1, 2, 5, 10, 20, ... with `mag * zmax <= DRAWN_ANGLE`
/// (to a relative 1e-6).
fn magnification(zmax: f64) -> f64 {
    let mut best = 1.0;
    for e in 0..7 {
        for m in [1.0, 2.0, 5.0] {
            let v = m * 10f64.powi(e);
            // (With a margin, so that sampling does not change M.)
            if v * zmax <= DRAWN_ANGLE * (1.0 + 1e-6) {
                best = v;
            }
        }
    }
    best
}

/// An angle [rad] with four significant digits.
fn angle(v: f64) -> String {
    if v == 0.0 || v.abs() >= 1e-3 {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

fn norm3(v: &[f64; 3]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

impl ManeuverView {
    fn new(
        robot: &ChaplyginRobot,
        tr: &Trajectory,
        start: [f64; 4],
        goal: Option<([f64; 3], [f64; 2])>,
        step: usize,
        title: String,
        subtitle: String,
    ) -> Self {
        let z: Vec<[f64; 3]> =
            tr.q.iter()
                .map(|q| robot.exponential_coordinates(q, &start))
                .collect();
        let zmax = z
            .iter()
            .chain(goal.as_ref().map(|g| &g.0))
            .map(norm3)
            .fold(0.0, f64::max);
        let mag = magnification(zmax);
        let axes = z.iter().map(|z| drawn_axes(&start, z, mag)).collect();
        let n = tr.t.len();
        let step = step.max(1);
        let mut frames: Vec<usize> = (0..n).step_by(step).collect();
        if frames.last() != Some(&(n - 1)) {
            frames.push(n - 1);
        }
        Self {
            t: tr.t.clone(),
            x: tr
                .q
                .iter()
                .map(|q| (q[POS] * 1e3, q[POS + 1] * 1e3))
                .collect(),
            z,
            goal: goal.map(|(z, x)| (z, (x[0] * 1e3, x[1] * 1e3))),
            radius: robot.params().radius,
            mag,
            axes,
            goal_axes: goal.map(|(zf, _)| drawn_axes(&start, &zf, mag)),
            frames,
            title,
            subtitle,
        }
    }
}

/// Write a maneuver: a .gif with one frame per drawn sample, or an .svg
/// with the whole motion (axes at nine instants). Returns the frame count.
fn write_maneuver(m: &ManeuverView, path: &Path) -> Result<usize> {
    if m.t.is_empty() {
        bail!("the trajectory is empty");
    }
    render(
        path,
        BALL_FRAME,
        50,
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

/// Chart margins and label areas of the panels [px].
const MARGIN: u32 = 8;
const X_LABELS: u32 = 34;
const Y_LABELS: u32 = 58;
const HEADER: u32 = 44;
/// Width of the key right of the z(t) plot [px].
const LEGEND_W: u32 = 64;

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
    let (left, right) = row.split_horizontally(BALL_FRAME.0 / 2);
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
    chart
        .configure_mesh()
        .disable_mesh()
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
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()?;
    let zn = norm3(&m.z[now]);
    let plot = chart.plotting_area().strip_coord_spec();
    let mag_text = if m.mag == 1.0 {
        "rotation to scale (×1)".to_string()
    } else {
        format!("rotation magnified ×{}", m.mag)
    };
    corner_text(
        &plot,
        Corner::UpperRight,
        &[
            (mag_text.as_str(), 17),
            (&format!("drawn: R(0)·exp({}·z(t))", m.mag), 13),
        ],
    )?;
    corner_text(
        &plot,
        Corner::LowerLeft,
        &[
            (&format!("true |z| = {} rad", angle(zn)), 13),
            (&format!("drawn: {} rad", angle(m.mag * zn)), 13),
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

#[derive(Clone, Copy, PartialEq, Eq)]
enum Corner {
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
        Corner::UpperRight => pad,
        Corner::LowerLeft | Corner::LowerRight => h as i32 - pad - total,
    };
    for (text, size) in lines {
        let font = TextStyle::from(("sans-serif", *size).into_font());
        let (tw, _) = area.estimate_text_size(text, &font)?;
        let x = match corner {
            Corner::LowerLeft => pad,
            Corner::UpperRight | Corner::LowerRight => w as i32 - pad - tw as i32,
        };
        area.draw(&Text::new(*text, (x, y), font))?;
        y += *size as i32 + 4;
    }
    Ok(())
}

/// The tick spacing, 1, 2 or 5 × 10^k, nearest above `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p10 = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|f| f * p10)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p10)
}

/// Tick labels with as many decimals as ticks `step` apart need.
fn tick_label(v: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    format!("{v:.decimals$}")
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
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in m.x.iter().chain(m.goal.as_ref().map(|g| &g.1)) {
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
    let path: Vec<(f64, f64)> = m.x.iter().map(pt).collect();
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
    let (xr, yr) = equal_aspect(
        (cx - half, cx + half),
        (cy - half, cy + half),
        plotting_px(w, h),
    );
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
        .light_line_style(BLACK.mix(0.06))
        .x_labels(((xr.1 - xr.0) / step).round() as usize + 1)
        .y_labels(((yr.1 - yr.0) / step).round() as usize + 1)
        .x_label_formatter(&fmt)
        .y_label_formatter(&fmt)
        .x_desc(format!("x1 [{unit}]"))
        .y_desc(format!("x2 [{unit}]"))
        .draw()?;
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
    if let Some((_, xf)) = &m.goal {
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
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()?;
    let plot = chart.plotting_area().strip_coord_spec();
    let travel_text = if travel >= 0.01 {
        format!("largest |x(t) − x(0)| = {travel:.2} {unit}")
    } else {
        format!("largest |x(t) − x(0)| = {travel:.2e} {unit}")
    };
    corner_text(&plot, Corner::LowerLeft, &[(travel_text.as_str(), 13)])?;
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
    let goal_values = m.goal.iter().flat_map(|g| g.0);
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
        if let Some((zf, _)) = &m.goal {
            let g = zf[i] * 1e3;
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
