//! Files of outcomes: CSV of sampled motions and their time-response plots.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use nonholonomic::sim::Trajectory;
use nonholonomic_models::api::Sampled;

/// Write a sampled motion as CSV (`csv`) and as a plot (`plot`), when asked.
pub fn write_sampled(s: &Sampled, csv: Option<&Path>, plot: Option<&Path>) -> Result<()> {
    if let Some(path) = csv {
        write_csv_named(path, &s.names, &s.inputs, &s.trajectory)?;
    }
    let Some(path) = plot else {
        return Ok(());
    };
    let tr = &s.trajectory;
    if s.panels.is_empty() {
        let goal: Option<Vec<f64>> = s.goals.iter().copied().collect();
        let spec = nonholonomic_viz::PlotSpec {
            title: s.title.clone(),
            states: s.names.clone(),
            state_units: s.units.clone(),
            inputs: s.inputs.clone(),
            input_units: s.input_units.clone(),
            goal,
        };
        return Ok(nonholonomic_viz::write_plot(path, tr, &spec)?);
    }
    let column = |k: usize| tr.q.iter().map(|q| q[k]).collect::<Vec<f64>>();
    let mut panels: Vec<nonholonomic_viz::Panel> = s
        .panels
        .iter()
        .map(|p| nonholonomic_viz::Panel {
            caption: p.caption.clone(),
            unit: p.unit.clone(),
            series: p
                .columns
                .iter()
                .map(|&k| nonholonomic_viz::PanelSeries {
                    name: s.names[k].clone(),
                    values: column(k),
                    goal: s.goals[k],
                })
                .collect(),
        })
        .collect();
    panels.push(nonholonomic_viz::Panel {
        caption: s.input_caption.clone(),
        unit: s.input_unit.clone(),
        series: s
            .inputs
            .iter()
            .enumerate()
            .map(|(j, name)| nonholonomic_viz::PanelSeries {
                name: name.clone(),
                values: tr.u.iter().map(|u| u[j]).collect(),
                goal: None,
            })
            .collect(),
    });
    Ok(nonholonomic_viz::write_panels(
        path, &s.title, &tr.t, &panels,
    )?)
}

/// Write t, states and controls as CSV with the given column names.
pub fn write_csv_named(
    path: &Path,
    states: &[String],
    inputs: &[String],
    t: &Trajectory,
) -> Result<()> {
    let file = std::fs::File::create(path)
        .with_context(|| format!("cannot create '{}'", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let header: Vec<String> = std::iter::once("t".to_string())
        .chain(states.iter().cloned())
        .chain(inputs.iter().cloned())
        .collect();
    writeln!(w, "{}", header.join(","))?;
    for k in 0..t.t.len() {
        let row: Vec<String> = std::iter::once(t.t[k])
            .chain(t.q[k].iter().copied())
            .chain(t.u[k].iter().copied())
            .map(|v| format!("{v:.17e}"))
            .collect();
        writeln!(w, "{}", row.join(","))?;
    }
    w.flush()
        .with_context(|| format!("cannot write '{}'", path.display()))?;
    Ok(())
}
