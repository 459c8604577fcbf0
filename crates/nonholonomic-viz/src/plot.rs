//! Time-response plots: states and controls against time, and stacked
//! panels each on its own scale. Keys sit right of the plotting areas, so
//! they never cover a curve; tick labels are plain numbers.

use std::path::Path;

use nonholonomic::plan::Bound;
use nonholonomic::sim::Trajectory;
use nonholonomic::system::ControlAffine;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ticks::plain_label;
use crate::{
    DESC_FONT, DrawResult, Format, LABEL_FONT, PALETTE, VizError, draw_error, font, format_of,
};

/// Width and height of the time-response plots \[px\].
pub const SIZE: (u32, u32) = (1000, 700);
/// Width of the key right of each plot [px].
const KEY_W: u32 = 170;

/// What to draw in a time-response plot ([`write_plot`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlotSpec {
    /// Title line (model, task, status).
    pub title: String,
    /// State names.
    pub states: Vec<String>,
    /// Unit of each state, if known (e.g. "rad"); missing entries are unknown.
    pub state_units: Vec<Option<String>>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Unit of each input, if known (e.g. "rad/s").
    pub input_units: Vec<Option<String>>,
    /// Goal state, drawn as dashed levels at the end of the horizon.
    pub goal: Option<Vec<f64>>,
    /// Bounds on states (`index`: the state): the range outside them is
    /// shaded in the state's colour, dashed at the limit (key: "limits").
    pub state_limits: Vec<Bound>,
    /// Bounds on inputs (`index`: the input), drawn alike.
    pub input_limits: Vec<Bound>,
}

impl PlotSpec {
    /// The plot of a trajectory of `system`: its state and input names; the
    /// units it implies (angles in rad; an input that is the rate of an
    /// angle in rad/s; others unknown).
    pub fn for_system<S: ControlAffine + ?Sized>(title: impl Into<String>, system: &S) -> Self {
        let states = system.state_names();
        let inputs = system.input_names();
        let (state_units, input_units) = nonholonomic_models::api::implied_units(system);
        Self {
            title: title.into(),
            states,
            state_units,
            inputs,
            input_units,
            goal: None,
            state_limits: Vec::new(),
            input_limits: Vec::new(),
        }
    }
    /// The same plot with the goal state `goal`.
    pub fn with_goal(mut self, goal: &[f64]) -> Self {
        self.goal = Some(goal.to_vec());
        self
    }
}

/// The padded range of `values` ((-1, 1) when there are none).
pub(crate) fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08)
        .max(1e-3 * hi.abs().max(lo.abs()))
        .max(1e-12);
    (lo - pad, hi + pad)
}

/// "name [unit]", or the name alone.
fn with_unit(name: &str, unit: Option<&str>) -> String {
    match unit {
        Some(u) => format!("{name} [{u}]"),
        None => name.to_string(),
    }
}

/// The axis label of a group: "what [unit]" when all share a known unit.
fn group_label(what: &str, units: &[Option<String>], n: usize) -> String {
    let first = units.first().cloned().flatten();
    let shared = n > 0 && units.len() >= n && units[..n].iter().all(|u| *u == first);
    match first {
        Some(u) if shared => format!("{what} [{u}]"),
        _ => what.to_string(),
    }
}

/// Draw the time responses of `traj` into `path` (.svg or .png).
pub fn write_plot(path: &Path, traj: &Trajectory, spec: &PlotSpec) -> Result<(), VizError> {
    let fmt = format_of(path, &[Format::Svg, Format::Png])?;
    if traj.t.is_empty() || traj.q.len() != traj.t.len() {
        return Err(VizError::BadInput("the trajectory is empty".into()));
    }
    font::register();
    let err = draw_error(path);
    if fmt == Format::Svg {
        let root = SVGBackend::new(path, SIZE).into_drawing_area();
        draw(&root, traj, spec).map_err(&err)?;
        root.present().map_err(|e| err(e.into()))?;
    } else {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        draw(&root, traj, spec).map_err(&err)?;
        root.present().map_err(|e| err(e.into()))?;
    }
    Ok(())
}

/// How a key entry is drawn.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum KeyStyle {
    Line,
    Dashed,
    /// A light band with a dashed edge (limits).
    Band,
}

/// One entry of a key: a label and the line colour.
pub(crate) struct KeyEntry {
    pub label: String,
    pub color: RGBColor,
    pub style: KeyStyle,
}

/// A key (legend) at pixel (x, y) of `area`, one entry per line.
pub(crate) fn draw_key<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    entries: &[KeyEntry],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    for (i, e) in entries.iter().enumerate() {
        let y = y + 22 * i as i32;
        if e.style == KeyStyle::Band {
            area.draw(&Rectangle::new(
                [(x, y - 7), (x + 22, y)],
                e.color.mix(0.15).filled(),
            ))?;
        }
        if e.style != KeyStyle::Line {
            for k in 0..3 {
                let a = x + 8 * k;
                area.draw(&PathElement::new(
                    vec![(a, y), (a + 5, y)],
                    e.color.stroke_width(3),
                ))?;
            }
        } else {
            area.draw(&PathElement::new(
                vec![(x, y), (x + 22, y)],
                e.color.stroke_width(3),
            ))?;
        }
        area.draw(&Text::new(
            e.label.clone(),
            (x + 30, y - 8),
            ("sans-serif", 15),
        ))?;
    }
    Ok(())
}

/// Dashed goal levels over the last tenth of the horizon.
fn goal_dashes(
    t_end: f64,
    g: f64,
    color: RGBColor,
) -> impl Iterator<Item = PathElement<(f64, f64)>> {
    (0..5).map(move |k| {
        let a = t_end * (0.9 + 0.02 * k as f64);
        PathElement::new(vec![(a, g), (a + 0.01 * t_end, g)], color.stroke_width(3))
    })
}

/// One curve: label, colour, (t, value) points, goal level.
type Curve = (String, RGBColor, Vec<(f64, f64)>, Option<f64>);

/// One group of curves (states or controls) with its key on the right.
struct Group<'a> {
    caption: &'a str,
    y_desc: String,
    curves: Vec<Curve>,
    /// Bounds (curve, lower, upper), shaded in the curve's colour.
    limits: Vec<(usize, Option<f64>, Option<f64>)>,
}

/// The bounds of `limits` on the first `n` curves, as [`Group::limits`].
fn group_limits(limits: &[Bound], n: usize) -> Vec<(usize, Option<f64>, Option<f64>)> {
    limits
        .iter()
        .filter(|b| b.index < n)
        .map(|b| (b.index, b.lower, b.upper))
        .collect()
}

fn draw_group<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t_end: f64,
    g: &Group<'_>,
    y_label_area: u32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let values = g
        .curves
        .iter()
        .flat_map(|(_, _, p, goal)| p.iter().map(|(_, v)| *v).chain(*goal));
    let levels = g.limits.iter().flat_map(|(_, l, u)| [*l, *u]).flatten();
    let (lo, hi) = crate::limits::extend_range(bounds(values), levels);
    let (w, _) = area.dim_in_pixel();
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .margin_right(10 + KEY_W)
        .caption(g.caption, ("sans-serif", 16))
        .x_label_area_size(40)
        .y_label_area_size(y_label_area)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    let (xspan, yspan) = (t_end, hi - lo);
    let xfmt = move |v: &f64| plain_label(*v, xspan);
    let yfmt = move |v: &f64| plain_label(*v, yspan);
    chart
        .configure_mesh()
        .label_style(("sans-serif", LABEL_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .light_line_style(BLACK.mix(0.06))
        .y_labels(6)
        .x_desc("t [s]")
        .y_desc(g.y_desc.as_str())
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .draw()?;
    let mut banded = false;
    for &(i, lower, upper) in &g.limits {
        let color = g.curves.get(i).map_or(BLACK, |c| c.1);
        banded |=
            crate::limits::draw_bound_band(&mut chart, t_end, (lo, hi), (lower, upper), color)?;
    }
    let mut key = Vec::new();
    for (label, color, points, goal) in &g.curves {
        chart.draw_series(LineSeries::new(
            points.iter().copied(),
            color.stroke_width(2),
        ))?;
        if let Some(level) = goal {
            chart.draw_series(goal_dashes(t_end, *level, *color))?;
        }
        key.push(KeyEntry {
            label: label.clone(),
            color: *color,
            style: KeyStyle::Line,
        });
    }
    if g.curves.iter().any(|c| c.3.is_some()) {
        key.push(KeyEntry {
            label: "goal".into(),
            color: RGBColor(90, 90, 90),
            style: KeyStyle::Dashed,
        });
    }
    if banded {
        key.push(KeyEntry {
            label: crate::limits::LIMITS_LABEL.into(),
            color: RGBColor(90, 90, 90),
            style: KeyStyle::Band,
        });
    }
    draw_key(area, (w as i32 - KEY_W as i32 + 4, 44), &key)?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    traj: &Trajectory,
    spec: &PlotSpec,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(&spec.title, ("sans-serif", 22))?;
    let (top, bottom) = root.split_vertically(SIZE.1 * 55 / 100);
    let t_end = traj.t.last().copied().unwrap_or(1.0).max(f64::MIN_POSITIVE);
    let unit = |units: &[Option<String>], i: usize| units.get(i).cloned().flatten();
    let nx = traj.q.iter().map(Vec::len).min().unwrap_or(0);
    let nu = traj.u.iter().map(Vec::len).min().unwrap_or(0);
    let states = Group {
        caption: "states",
        y_desc: group_label("state", &spec.state_units, spec.states.len().min(nx)),
        curves: spec
            .states
            .iter()
            .take(nx)
            .enumerate()
            .map(|(i, name)| {
                (
                    with_unit(name, unit(&spec.state_units, i).as_deref()),
                    PALETTE[i % PALETTE.len()],
                    traj.t
                        .iter()
                        .zip(&traj.q)
                        .map(|(t, q)| (*t, q[i]))
                        .collect(),
                    spec.goal.as_ref().and_then(|g| g.get(i).copied()),
                )
            })
            .collect(),
        limits: group_limits(&spec.state_limits, spec.states.len().min(nx)),
    };
    draw_group(&top, t_end, &states, 60)?;
    let controls = Group {
        caption: "controls",
        y_desc: group_label("control", &spec.input_units, spec.inputs.len().min(nu)),
        curves: spec
            .inputs
            .iter()
            .take(nu)
            .enumerate()
            .map(|(j, name)| {
                (
                    with_unit(name, unit(&spec.input_units, j).as_deref()),
                    PALETTE[(j + 3) % PALETTE.len()],
                    traj.t
                        .iter()
                        .zip(&traj.u)
                        .map(|(t, u)| (*t, u[j]))
                        .collect(),
                    None,
                )
            })
            .collect(),
        limits: group_limits(&spec.input_limits, spec.inputs.len().min(nu)),
    };
    draw_group(&bottom, t_end, &controls, 60)?;
    Ok(())
}

/// One curve of a [`Panel`].
#[derive(Debug, Clone, PartialEq)]
pub struct PanelSeries {
    /// Name (in the key).
    pub name: String,
    /// Values at the sample times.
    pub values: Vec<f64>,
    /// Goal level, drawn dashed at the end, if any.
    pub goal: Option<f64>,
    /// Lower bound: the range below it is shaded (key: "limits").
    pub lower: Option<f64>,
    /// Upper bound: the range above it is shaded.
    pub upper: Option<f64>,
}

/// One panel of [`write_panels`]: a caption and named series over the
/// common time axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Caption (the quantity, e.g. "attitude z").
    pub caption: String,
    /// The unit of the vertical axis, if there is one (e.g. "rad").
    pub unit: Option<String>,
    /// The curves.
    pub series: Vec<PanelSeries>,
}

/// Stacked panels against time, each on its own scale (for quantities of
/// different sizes, e.g. attitude, position and velocities), into `path`
/// (.svg or .png).
pub fn write_panels(path: &Path, title: &str, t: &[f64], panels: &[Panel]) -> Result<(), VizError> {
    let fmt = format_of(path, &[Format::Svg, Format::Png])?;
    if t.is_empty() || panels.is_empty() {
        return Err(VizError::BadInput("no samples or no panels".into()));
    }
    if let Some(s) = panels
        .iter()
        .flat_map(|p| &p.series)
        .find(|s| s.values.len() != t.len())
    {
        return Err(VizError::BadInput(format!(
            "series '{}' has {} values for {} times",
            s.name,
            s.values.len(),
            t.len()
        )));
    }
    font::register();
    let err = draw_error(path);
    let size = (SIZE.0, 230 * panels.len() as u32 + 40);
    if fmt == Format::Svg {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_panels(&root, title, t, panels).map_err(&err)?;
        root.present().map_err(|e| err(e.into()))?;
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_panels(&root, title, t, panels).map_err(&err)?;
        root.present().map_err(|e| err(e.into()))?;
    }
    Ok(())
}

fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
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
    for (area, panel) in root.split_evenly((panels.len(), 1)).iter().zip(panels) {
        let caption = with_unit(&panel.caption, panel.unit.as_deref());
        let g = Group {
            caption: &caption,
            y_desc: panel
                .unit
                .as_ref()
                .map_or(String::new(), |u| format!("[{u}]")),
            curves: panel
                .series
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    (
                        s.name.clone(),
                        PALETTE[i % PALETTE.len()],
                        t.iter().copied().zip(s.values.iter().copied()).collect(),
                        s.goal,
                    )
                })
                .collect(),
            limits: panel
                .series
                .iter()
                .enumerate()
                .filter(|(_, s)| s.lower.is_some() || s.upper.is_some())
                .map(|(i, s)| (i, s.lower, s.upper))
                .collect(),
        };
        draw_group(area, t_end, &g, 90)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj() -> Trajectory {
        let t: Vec<f64> = (0..=50).map(|k| k as f64 / 50.0).collect();
        Trajectory {
            q: t.iter().map(|t| vec![t.sin(), 0.05 * t]).collect(),
            u: t.iter().map(|t| vec![t.cos()]).collect(),
            t,
        }
    }

    #[test]
    fn plots_have_units_plain_ticks_and_keys_outside() {
        let dir = std::env::temp_dir().join(format!("nh-viz-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("p.svg");
        let spec = PlotSpec {
            title: "test".into(),
            states: vec!["theta".into(), "x".into()],
            state_units: vec![Some("rad".into()), None],
            inputs: vec!["s".into()],
            input_units: vec![Some("rad/s".into())],
            goal: Some(vec![0.8, 0.05]),
            ..PlotSpec::default()
        };
        write_plot(&path, &traj(), &spec).expect("plot");
        let svg = std::fs::read_to_string(&path).expect("svg");
        let texts = crate::svg_texts(&svg);
        for needle in ["t [s]", "theta [rad]", "control [rad/s]", "goal", "x"] {
            assert!(
                texts.iter().any(|t| t == needle),
                "no '{needle}' in {texts:?}"
            );
        }
        // Plain tick labels: "0.2", "-0.5", never "5.000e-2".
        assert!(texts.iter().any(|t| t == "0.2"), "{texts:?}");
        assert!(
            texts.iter().all(|t| !t.contains("e-") && !t.contains("e+")),
            "a tick label in exponent form: {texts:?}"
        );
        assert!(write_plot(&dir.join("p.bmp"), &traj(), &spec).is_err());
        assert!(write_plot(&path, &Trajectory::default(), &spec).is_err());
        let bad = [Panel {
            caption: "c".into(),
            unit: None,
            series: vec![PanelSeries {
                name: "a".into(),
                values: vec![1.0],
                goal: None,
                lower: None,
                upper: None,
            }],
        }];
        assert!(write_panels(&path, "t", &[0.0, 1.0], &bad).is_err());
    }

    fn bound(index: usize, lower: Option<f64>, upper: Option<f64>) -> Bound {
        Bound {
            name: String::new(),
            index,
            lower,
            upper,
        }
    }

    #[test]
    fn near_limits_are_shaded_with_a_key_far_ones_are_off_the_scale() {
        let dir = std::env::temp_dir().join(format!("nh-viz-limits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("p.svg");
        let spec = |state_limits, input_limits| PlotSpec {
            title: "test".into(),
            states: vec!["theta".into(), "x".into()],
            inputs: vec!["s".into()],
            state_limits,
            input_limits,
            ..PlotSpec::default()
        };
        let texts = |spec: &PlotSpec| {
            write_plot(&path, &traj(), spec).expect("plot");
            crate::svg_texts(&std::fs::read_to_string(&path).expect("svg"))
        };
        // theta = sin t ≤ 0.84 under the bound 0.9: shaded, keyed.
        let near = texts(&spec(vec![bound(0, None, Some(0.9))], vec![]));
        assert!(near.iter().any(|t| t == "limits"), "{near:?}");
        // An input bound near the data (u = cos t ≥ 0.54) is drawn too.
        let input = texts(&spec(vec![], vec![bound(0, Some(0.5), None)]));
        assert!(input.iter().any(|t| t == "limits"), "{input:?}");
        // Bounds far from the data stay off the scale: no band, no key, and
        // the tick labels stay those of the data (below 2).
        let far = texts(&spec(vec![bound(0, Some(-1e3), Some(1e3))], vec![]));
        assert!(!far.iter().any(|t| t == "limits"), "{far:?}");
        assert!(
            far.iter()
                .filter_map(|t| t.parse::<f64>().ok())
                .all(|v| v.abs() < 2.0),
            "{far:?}"
        );
        // Stacked panels draw a series' bounds alike.
        let panels = [Panel {
            caption: "c".into(),
            unit: None,
            series: vec![PanelSeries {
                name: "a".into(),
                values: vec![0.0, 1.0],
                goal: None,
                lower: Some(-0.1),
                upper: None,
            }],
        }];
        write_panels(&path, "t", &[0.0, 1.0], &panels).expect("panels");
        let svg = crate::svg_texts(&std::fs::read_to_string(&path).expect("svg"));
        assert!(svg.iter().any(|t| t == "limits"), "{svg:?}");
    }
}
