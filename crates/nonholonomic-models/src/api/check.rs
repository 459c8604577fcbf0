//! A model file's summary (`nonholonomic check-model`): what it declares,
//! its default task and the growth vector there; for a `[chaplygin]` body,
//! its parameters and the connection A(Γ) at rest with Γ = e₃.

use std::fmt;

use nonholonomic::analysis::{AnalysisOptions, analyze};
use nonholonomic::plan::Task;
use nonholonomic::system::ControlAffine;
use serde::{Deserialize, Serialize};

use super::{ApiError, Model, Result};
use crate::chaplygin::{ChaplyginParams, ChaplyginRobot};
use crate::registry;

/// A checked model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ModelCheck {
    /// A control-affine model file.
    File(FileCheck),
    /// A `[chaplygin]` body file.
    Chaplygin(ChaplyginCheck),
}

/// The summary of a control-affine model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileCheck {
    /// The file.
    pub file: String,
    /// The model's name.
    pub name: String,
    /// Its description.
    pub description: String,
    /// State names.
    pub states: Vec<String>,
    /// Which states are angles.
    pub angles: Vec<bool>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Parameters with their values.
    pub params: serde_json::Map<String, serde_json::Value>,
    /// Named expressions.
    pub expressions: Vec<String>,
    /// Whether the drift vanishes.
    pub driftless: bool,
    /// The `[task]` table.
    pub task: Option<Task>,
    /// The growth vector at the task's start.
    pub growth_vector: Option<Vec<usize>>,
    /// Whether the fields are bracket generating there.
    pub bracket_generating: Option<bool>,
}

/// The summary of a `[chaplygin]` body file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChaplyginCheck {
    /// The file.
    pub file: String,
    /// Always "chaplygin".
    pub kind: String,
    /// The body and actuators.
    pub params: ChaplyginParams,
    /// State names.
    pub states: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
    /// A(Γ) at rest with Γ = e₃ (its columns).
    pub connection_at_e3: Vec<[f64; 3]>,
    /// Δ(Γ) at rest with Γ = e₃.
    pub delta_at_e3: Vec<f64>,
    /// "rotors" or "sliders" (not serialized).
    #[serde(skip)]
    actuator_kind: &'static str,
}

impl Model {
    /// Check a model file: its declarations, default task and growth vector
    /// there (or, for a `[chaplygin]` body, its connection at rest).
    pub fn check(&self) -> Result<ModelCheck> {
        let file = self.name.clone();
        match &self.system {
            registry::Model::Chaplygin(robot) => Ok(ModelCheck::Chaplygin(chaplygin(file, robot))),
            registry::Model::File(fm) => {
                let task = fm.task().cloned();
                let growth = match &task {
                    Some(t) => Some(analyze(
                        &self.system,
                        &t.start,
                        &AnalysisOptions::default(),
                    )?),
                    None => None,
                };
                Ok(ModelCheck::File(FileCheck {
                    file,
                    name: fm.name().to_string(),
                    description: fm.description().to_string(),
                    states: self.state_names(),
                    angles: (0..self.nx()).map(|i| self.system.is_angle(i)).collect(),
                    inputs: self.input_names(),
                    params: fm
                        .params()
                        .into_iter()
                        .map(|(k, v)| (k, serde_json::json!(v)))
                        .collect(),
                    expressions: fm.expression_names(),
                    driftless: self.system.is_driftless(),
                    growth_vector: growth.as_ref().map(|g| g.growth_vector.clone()),
                    bracket_generating: growth.as_ref().map(|g| g.bracket_generating),
                    task,
                }))
            }
            _ => Err(ApiError::Request(format!(
                "'{}' is a built-in model, not a model file; give a path ending in .toml",
                self.name
            ))),
        }
    }
}

fn chaplygin(file: String, robot: &ChaplyginRobot) -> ChaplyginCheck {
    let (a, delta) = robot.connection(&[0.0, 0.0, 1.0], &vec![0.0; robot.actuators()]);
    ChaplyginCheck {
        file,
        kind: "chaplygin".into(),
        params: robot.params().clone(),
        states: robot.state_names(),
        inputs: robot.input_names(),
        connection_at_e3: a,
        delta_at_e3: delta,
        actuator_kind: if robot.has_rotors() {
            "rotors"
        } else {
            "sliders"
        },
    }
}

impl fmt::Display for ModelCheck {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::File(c) => {
                writeln!(f, "{}: model '{}' is valid", c.file, c.name)?;
                if !c.description.is_empty() {
                    writeln!(f, "  {}", c.description)?;
                }
                let states: Vec<String> = c
                    .states
                    .iter()
                    .zip(&c.angles)
                    .map(|(n, &a)| if a { format!("{n} (angle)") } else { n.clone() })
                    .collect();
                writeln!(f, "  {} states: {}", c.states.len(), states.join(", "))?;
                writeln!(f, "  {} inputs: {}", c.inputs.len(), c.inputs.join(", "))?;
                let p: Vec<String> = c.params.iter().map(|(k, v)| format!("{k} = {v}")).collect();
                writeln!(
                    f,
                    "  parameters: {}",
                    if p.is_empty() {
                        "(none)".to_string()
                    } else {
                        p.join(", ")
                    }
                )?;
                if !c.expressions.is_empty() {
                    writeln!(f, "  expressions: {}", c.expressions.join(", "))?;
                }
                writeln!(
                    f,
                    "  drift: {}",
                    if c.driftless {
                        "vanishes (driftless)"
                    } else {
                        "present"
                    }
                )?;
                match (&c.task, &c.growth_vector, c.bracket_generating) {
                    (Some(t), Some(g), Some(b)) => write!(
                        f,
                        "  default task {}: start {:?}, goal {:?}, T = {}; growth vector at the start {:?} ({})",
                        t.name,
                        t.start,
                        t.goal,
                        t.horizon,
                        g,
                        if b {
                            "bracket generating"
                        } else {
                            "not bracket generating"
                        }
                    ),
                    _ => write!(f, "  no default task ([task] table)"),
                }
            }
            Self::Chaplygin(c) => {
                let p = &c.params;
                writeln!(
                    f,
                    "{}: Chaplygin {} with {} {} is valid (M(Γ) positive definite)",
                    c.file,
                    if p.com == [0.0; 3] { "sphere" } else { "top" },
                    c.inputs.len(),
                    c.actuator_kind
                )?;
                writeln!(
                    f,
                    "  radius {}, mass {}, centre of mass {:?}, gravity {}",
                    p.radius, p.mass, p.com, p.gravity
                )?;
                writeln!(f, "  J = {:?}", p.inertia)?;
                writeln!(f, "  {} states: {}", c.states.len(), c.states.join(", "))?;
                writeln!(f, "  A(e3) columns: {:?}", c.connection_at_e3)?;
                write!(
                    f,
                    "  plan, simulate, analyze, animate and report take it with --model {}",
                    c.file
                )
            }
        }
    }
}
