//! Sampled motions for files and pictures: a trajectory with its column
//! names, goals and panel layout, independent of the model kind.

use nonholonomic::sim::Trajectory;
use serde::{Deserialize, Serialize};

/// A group of state columns drawn on one scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Panel {
    /// Caption with units, e.g. "contact point x [m]".
    pub caption: String,
    /// Indices into [`Sampled::names`].
    pub columns: Vec<usize>,
}

/// A sampled motion: times, states (in the coordinates the outcome reports,
/// e.g. the paper's z, x, ω, r, ṙ for a Chaplygin maneuver), inputs.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Sampled {
    /// Title for pictures.
    pub title: String,
    /// Names of the state columns.
    pub names: Vec<String>,
    /// Names of the inputs.
    pub inputs: Vec<String>,
    /// The samples.
    pub trajectory: Trajectory,
    /// The goal of each state column, where it has one.
    pub goals: Vec<Option<f64>>,
    /// How the columns group into panels on their own scales (empty: one
    /// panel of states and one of inputs); the inputs are always the last panel.
    pub panels: Vec<Panel>,
    /// Caption of the inputs' panel.
    pub input_caption: String,
}

impl Sampled {
    /// A trajectory in the model's own coordinates, with `goal` marked.
    pub fn plain(
        title: String,
        names: Vec<String>,
        inputs: Vec<String>,
        trajectory: Trajectory,
        goal: Option<&[f64]>,
    ) -> Self {
        let goals = (0..names.len())
            .map(|i| goal.and_then(|g| g.get(i).copied()))
            .collect();
        Self {
            title,
            names,
            inputs,
            trajectory,
            goals,
            panels: Vec::new(),
            input_caption: "controls".into(),
        }
    }
}
