//! `nonholonomic animate`.

use anyhow::{Context, Result, bail};
use nonholonomic::plan::{self, PlannerOptions};
use nonholonomic::sim::{self, IntegratorOptions, Trajectory};
use nonholonomic_models::SrcManipulator;
use nonholonomic_models::registry::{self, Model};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{check_state, parametrization, resolve_model};
use crate::Outcome;
use crate::args::AnimateArgs;
use crate::control::ControlFile;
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
            let c = ControlFile::read(path)?;
            let param = parametrization(c.spec()?, c.horizon, &resolved.model)?;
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

/// Draw the motion `traj` of `model` into `path` (.gif: one frame per sample;
/// .svg: a stroboscopic picture); returns the number of frames.
pub fn write_animation(
    model: &Model,
    traj: &Trajectory,
    title: &str,
    path: &std::path::Path,
) -> Result<usize> {
    let fmt = format(path, &[Format::Gif, Format::Svg])?;
    let all = scenes(model, traj);
    let ext = extent(&all);
    register_font();
    let err = |e: String| anyhow::anyhow!("cannot draw '{}': {e}", path.display());
    match fmt {
        Format::Gif => {
            let root = BitMapBackend::gif(path, FRAME, 50)
                .map_err(|e| err(e.to_string()))?
                .into_drawing_area();
            for (k, s) in all.iter().enumerate() {
                let t = traj.t[k];
                draw_frame(&root, &format!("{title}, t = {t:.2} s"), ext, &[s])
                    .map_err(|e| err(e.to_string()))?;
                root.present().map_err(|e| err(e.to_string()))?;
            }
        }
        _ => {
            let root = SVGBackend::new(path, FRAME).into_drawing_area();
            let step = (all.len() / 8).max(1);
            let picked: Vec<&Scene> = all.iter().step_by(step).chain(all.last()).collect();
            draw_frame(&root, title, ext, &picked).map_err(|e| err(e.to_string()))?;
            root.present().map_err(|e| err(e.to_string()))?;
        }
    }
    Ok(all.len())
}
