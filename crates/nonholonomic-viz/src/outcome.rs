//! Pictures of the facade's outcomes: a sampled motion's time responses, an
//! animation's scene data, and the report page of a model's plans — one
//! implementation for the command line and the Python package.

use std::path::{Path, PathBuf};

use nonholonomic_models::api::{
    self, AnimateRequest, Animation, ApiError, GridOutcome, Picture, PlanMethod, PlanOutcome,
    PlanRequest, Sampled,
};

use nonholonomic::plan::Bound;

use crate::{Format, Page, Panel, PanelSeries, PlotSpec, VizError, format_of};

/// Draw a sampled motion into `path` (.svg or .png): one panel of states and
/// one of inputs, or the panels the outcome asks for (a Chaplygin maneuver's
/// z, x, ω, r, ṙ, u); the range outside each of its state and input bounds
/// is shaded on the panel of that column (key "limits").
pub fn write_sampled(path: &Path, s: &Sampled) -> Result<(), VizError> {
    let tr = &s.trajectory;
    if s.panels.is_empty() {
        let goal: Option<Vec<f64>> = s.goals.iter().copied().collect();
        let spec = PlotSpec {
            title: s.title.clone(),
            states: s.names.clone(),
            state_units: s.units.clone(),
            inputs: s.inputs.clone(),
            input_units: s.input_units.clone(),
            goal,
            state_limits: s.state_limits.clone(),
            input_limits: s.input_limits.clone(),
        };
        return crate::write_plot(path, tr, &spec);
    }
    let column = |k: usize| tr.q.iter().map(|q| q[k]).collect::<Vec<f64>>();
    let limit = |limits: &[Bound], k: usize| {
        limits
            .iter()
            .find(|b| b.index == k)
            .map_or((None, None), |b| (b.lower, b.upper))
    };
    let mut panels: Vec<Panel> = s
        .panels
        .iter()
        .map(|p| Panel {
            caption: p.caption.clone(),
            unit: p.unit.clone(),
            series: p
                .columns
                .iter()
                .map(|&k| {
                    let (lower, upper) = limit(&s.state_limits, k);
                    PanelSeries {
                        name: s.names[k].clone(),
                        values: column(k),
                        goal: s.goals[k],
                        lower,
                        upper,
                    }
                })
                .collect(),
        })
        .collect();
    panels.push(Panel {
        caption: s.input_caption.clone(),
        unit: s.input_unit.clone(),
        series: s
            .inputs
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let (lower, upper) = limit(&s.input_limits, j);
                PanelSeries {
                    name: name.clone(),
                    values: tr.u.iter().map(|u| u[j]).collect(),
                    goal: None,
                    lower,
                    upper,
                }
            })
            .collect(),
    });
    crate::write_panels(path, &s.title, &tr.t, &panels)
}

/// Draw a σ-map (`singularity --grid --plot`) into `path` (.svg or .png):
/// log10 λ_min/λ_max of the Gramian (7) on viridis with a colour bar, and the
/// model's singular set drawn over it where the outcome names one.
pub fn write_sigma_map(path: &Path, map: &GridOutcome) -> Result<(), VizError> {
    let cells: Vec<(f64, f64, f64)> = map
        .cells
        .iter()
        .map(|c| (c.coordinate, c.param, c.ratio))
        .collect();
    crate::write_heat_map(
        path,
        &crate::HeatMap {
            title: format!(
                "log10 λmin/λmax of the Gramian (7) — {}, family {}",
                map.model, map.family
            ),
            x_label: map.coordinate_label.clone(),
            y_label: map.param_label.clone(),
            value_label: "log10 λmin/λmax".into(),
            cells: &cells,
            grid: map.shape,
            log10: true,
            lines: map.singular_set.as_ref().map(|label| crate::VerticalLines {
                period: std::f64::consts::PI,
                label: label.clone(),
            }),
        },
    )
}

/// Render an animation into `path` (.gif: one frame per sample; .svg: one
/// stroboscopic picture); returns what was written, e.g. "60 frames".
pub fn write_animation(path: &Path, anim: &Animation) -> Result<String, VizError> {
    let gif = format_of(path, &[Format::Gif, Format::Svg])? == Format::Gif;
    Ok(match &anim.picture {
        Picture::Scene(s) => format!("{} frames", crate::write_scene(path, s)?),
        Picture::Maneuver(v) => {
            let n = crate::write_maneuver(path, v)?;
            if gif {
                format!("{n} frames")
            } else {
                "one picture of the whole motion".to_string()
            }
        }
    })
}

/// A table's column heads and its rows (label, cells).
type Table = (Vec<String>, Vec<(String, Vec<String>)>);

/// The constraint table of a plan with limits: per limit its kind, what it
/// says, its smallest margin on the dense check grid and where.
fn constraint_table(plan: &PlanOutcome) -> Option<Table> {
    let margins = match plan {
        PlanOutcome::Task(p) => p.constraints.as_ref(),
        PlanOutcome::Maneuver(p) => p.constraints.as_ref(),
    }?;
    let columns = ["kind", "limit", "smallest margin", "at t [s]"].map(String::from);
    let rows = margins
        .iter()
        .map(|c| {
            let violated = if c.margin < -nonholonomic::plan::constraints::VIOLATION_TOL {
                " (violated)"
            } else {
                ""
            };
            let cells = vec![
                c.kind.as_str().replace('_', " "),
                c.description.clone(),
                format!("{:.3e}{violated}", c.margin),
                format!("{:.4}", c.t),
            ];
            (c.name.clone(), cells)
        })
        .collect();
    Some((columns.to_vec(), rows))
}

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A plan or animation request was refused.
    #[error(transparent)]
    Api(#[from] ApiError),
    /// A picture or the page could not be drawn or written.
    #[error(transparent)]
    Viz(#[from] VizError),
}

/// What a report page shows, and where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The page (`DIR/index.html`).
    pub page: PathBuf,
    /// The plans, in the page's order.
    pub plans: Vec<PlanOutcome>,
}

impl Report {
    /// The last plan (the exact one of a Chaplygin model).
    pub fn last(&self) -> Option<&PlanOutcome> {
        self.plans.last()
    }
}

/// Write one self-contained HTML page into `dir` (created if needed): the
/// problem of `base`, the results of every planner the model has (a
/// Chaplygin model with three rotors: the perturbative plan of Sec. 6 and the
/// exact plan side by side), their time responses (`plan0.png`, ...), the
/// animation of the last plan (`animation.gif`) and `command`, the command
/// that reproduces the page. `what` names the problem in the title (a task's
/// name, or the model's).
pub fn write_report(
    model: &api::Model,
    base: &PlanRequest,
    what: &str,
    dir: &Path,
    command: &str,
) -> Result<Report, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| VizError::Io {
        action: "create the folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let caps = model.capabilities();
    let methods = if caps.perturbative_planner {
        vec![PlanMethod::Perturbation, PlanMethod::Jacobian]
    } else if caps.maneuvers {
        vec![PlanMethod::Jacobian]
    } else {
        vec![base.method]
    };
    let base = PlanRequest {
        trajectory: true,
        samples: 400,
        ..base.clone()
    };
    let mut plans = Vec::new();
    let mut plots = Vec::new();
    for (i, &method) in methods.iter().enumerate() {
        let outcome = model.plan(&PlanRequest {
            method,
            ..base.clone()
        })?;
        let path = dir.join(format!("plan{i}.png"));
        if let Some(s) = outcome.sampled() {
            write_sampled(&path, s)?;
            plots.push((outcome.label(), path));
        }
        plans.push(outcome);
    }
    let Some(last) = plans.last() else {
        return Err(ApiError::Request("the model has no planner".into()).into());
    };
    let anim_path = dir.join("animation.gif");
    let anim = model.animate(&AnimateRequest {
        plan: PlanRequest {
            trajectory: false,
            ..base.clone()
        },
        method: caps.maneuvers.then(|| methods[methods.len() - 1]),
        frames: 48,
        ..AnimateRequest::default()
    })?;
    write_animation(&anim_path, &anim)?;
    let names: Vec<String> = plans.iter().map(PlanOutcome::label).collect();
    let rows: Vec<(String, Vec<String>)> = last
        .result_rows()
        .into_iter()
        .enumerate()
        .map(|(k, (label, _))| {
            let cells = plans
                .iter()
                .map(|o| {
                    o.result_rows()
                        .get(k)
                        .map(|r| r.1.clone())
                        .unwrap_or_default()
                })
                .collect();
            (label, cells)
        })
        .collect();
    let mut html = Page::new(format!("nonholonomic report: {what}"));
    html.heading(1, &format!("Motion plan: {what} on {}", model.name()))
        .heading(2, "Problem")
        .table(&last.problem_rows())
        .heading(2, "Results")
        .column_table(&names, &rows);
    if let Some((columns, rows)) = constraint_table(last) {
        html.heading(2, &format!("Constraints ({})", last.label()))
            .column_table(&columns, &rows);
    }
    html.heading(2, "Time responses");
    for (i, (caption, path)) in plots.iter().enumerate() {
        html.heading(3, caption);
        html.image_file(&format!("plot{i}"), caption, path)?;
    }
    html.heading(2, &format!("Motion ({})", anim.title));
    html.image_file("animation", "animation of the motion", &anim_path)?
        .heading(2, "Reproduce")
        .command(command);
    let page = dir.join("index.html");
    html.write(&page)?;
    Ok(Report { page, plans })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_with_limits_has_a_constraint_table_one_without_none() {
        let file = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../examples/models/unicycle-doorway.toml"
        );
        let model = api::Model::new(file, &[]).expect("loads");
        let req = PlanRequest {
            basis: Some(nonholonomic::param::BasisSpec::Fourier { harmonics: 3 }),
            ..PlanRequest::default()
        };
        let plan = model.plan(&req).expect("plans");
        let (columns, rows) = constraint_table(&plan).expect("a table");
        assert_eq!(columns.len(), 4);
        let names: Vec<&str> = rows.iter().map(|r| r.0.as_str()).collect();
        assert_eq!(names, ["v", "upper jamb", "lower jamb"]);
        assert_eq!(rows[0].1[0], "input bound");
        assert!(
            rows.iter().all(|r| !r.1[2].contains("violated")),
            "{rows:?}"
        );
        let free = api::Model::new("unicycle", &[]).expect("model");
        let plan = free.plan(&PlanRequest::default()).expect("plans");
        assert!(constraint_table(&plan).is_none());
    }
}
