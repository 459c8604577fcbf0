//! Sampled motions for files and pictures: a trajectory with its column
//! names, goals and panel layout, independent of the model kind.

use nonholonomic::plan::{Bound, Constraints};
use nonholonomic::sim::Trajectory;
use nonholonomic::system::ControlAffine;
use serde::{Deserialize, Serialize};

/// A group of state columns drawn on one scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Panel {
    /// Caption with units, e.g. "contact point x (m)".
    pub caption: String,
    /// The unit of the panel's vertical axis, if there is one.
    pub unit: Option<String>,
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
    /// Unit of each state column, where known (e.g. "rad").
    pub units: Vec<Option<String>>,
    /// Names of the inputs.
    pub inputs: Vec<String>,
    /// Unit of each input, where known (e.g. "rad/s").
    pub input_units: Vec<Option<String>>,
    /// The samples.
    pub trajectory: Trajectory,
    /// The same samples in the model's own coordinates, when `trajectory`
    /// holds others (a Chaplygin maneuver's z, x, ω, r, ṙ).
    #[serde(default)]
    pub model_trajectory: Option<Trajectory>,
    /// The goal of each state column, where it has one.
    pub goals: Vec<Option<f64>>,
    /// How the columns group into panels on their own scales (empty: one
    /// panel of states and one of inputs); the inputs are always the last panel.
    pub panels: Vec<Panel>,
    /// Caption of the inputs' panel.
    pub input_caption: String,
    /// Unit of the inputs' panel, if they share one.
    pub input_unit: Option<String>,
    /// The plan's state bounds lo ≤ qᵢ ≤ hi, `index` being the column in
    /// [`Sampled::names`]; plots shade the range outside them on the
    /// column's panel (empty: none; absent in older files).
    #[serde(default)]
    pub state_limits: Vec<Bound>,
    /// The plan's input bounds lo ≤ uⱼ ≤ hi, `index` being the input in
    /// [`Sampled::inputs`]; shaded on the inputs' panel.
    #[serde(default)]
    pub input_limits: Vec<Bound>,
}

/// The units a system implies for its states and inputs: angles in rad, an
/// input that drives an angle directly in rad/s, others unknown (`None`).
pub fn implied_units<S: ControlAffine + ?Sized>(
    system: &S,
) -> (Vec<Option<String>>, Vec<Option<String>>) {
    let n = system.nx();
    let states = (0..n)
        .map(|i| system.is_angle(i).then(|| "rad".to_string()))
        .collect();
    let inputs = (0..system.nu())
        .map(|j| {
            system
                .direct_input(j)
                .filter(|&i| i < n && system.is_angle(i))
                .map(|_| "rad/s".to_string())
        })
        .collect();
    (states, inputs)
}

impl Sampled {
    /// A trajectory of `system` in its own coordinates, with `goal` marked
    /// and the units the system implies: angles in rad, an input that is the
    /// rate of an angle in rad/s, others unknown.
    pub fn plain<S: ControlAffine + ?Sized>(
        title: String,
        system: &S,
        trajectory: Trajectory,
        goal: Option<&[f64]>,
    ) -> Self {
        let names = system.state_names();
        let inputs = system.input_names();
        let goals = (0..names.len())
            .map(|i| goal.and_then(|g| g.get(i).copied()))
            .collect();
        let (units, input_units) = implied_units(system);
        Self {
            title,
            names,
            units,
            inputs,
            input_units,
            trajectory,
            model_trajectory: None,
            goals,
            panels: Vec::new(),
            input_caption: "controls".into(),
            input_unit: None,
            state_limits: Vec::new(),
            input_limits: Vec::new(),
        }
    }

    /// The same motion with the bounds of `limits` to draw: a state bound
    /// goes on the column of the same name (or, when the columns are the
    /// model's own coordinates, on its index), an input bound on its input;
    /// a bound with no column here (e.g. on a quaternion component of a
    /// Chaplygin maneuver, drawn in z) is left out. Path constraints are
    /// not time plots' business (see the ground tracks of
    /// [`crate::scene`]).
    pub fn with_limits(mut self, limits: &Constraints) -> Self {
        let own = self.model_trajectory.is_none();
        self.state_limits = limits
            .state_bounds
            .iter()
            .filter_map(|b| {
                let column = self.names.iter().position(|n| *n == b.name);
                let column = column.or((own && b.index < self.names.len()).then_some(b.index))?;
                Some(Bound {
                    index: column,
                    ..b.clone()
                })
            })
            .collect();
        self.input_limits = limits
            .input_bounds
            .iter()
            .filter(|b| b.index < self.inputs.len())
            .cloned()
            .collect();
        self
    }
}
