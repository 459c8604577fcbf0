//! Built-in models by name, with their parameters and default tasks.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use nonholonomic::plan::Task;
use nonholonomic::system::{ControlAffine, Scalar};
use thiserror::Error;

use crate::chaplygin::{ChaplyginError, ChaplyginParams, ChaplyginRobot};
use crate::file_model::{FileModel, FileModelError};
use crate::reference::{Brockett, ChainedForm, KinematicCar, Unicycle};
use crate::src_manipulator::{SrcForm, SrcManipulator, SrcParams};

/// Errors in choosing or parametrizing a built-in model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// No model of that name.
    #[error("unknown model '{name}'; known models: {known}")]
    UnknownModel {
        /// The name given.
        name: String,
        /// The names available.
        known: String,
    },
    /// No parameter of that name.
    #[error("model '{model}' has no parameter '{name}'; its parameters are: {known}")]
    UnknownParameter {
        /// The model.
        model: String,
        /// The name given.
        name: String,
        /// The parameters available.
        known: String,
    },
    /// A parameter value outside its range.
    #[error("parameter '{name}' = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: String,
        /// The value given.
        value: f64,
        /// Why and how to fix it.
        reason: String,
    },
    /// Chaplygin sphere/top parameters that do not describe a body.
    #[error(transparent)]
    Chaplygin(#[from] ChaplyginError),
    /// No built-in task of that name.
    #[error("unknown task '{name}'; known tasks: {known}")]
    UnknownTask {
        /// The name given.
        name: String,
        /// The tasks available.
        known: String,
    },
    /// A model file that cannot be read or is not a valid model.
    #[error(transparent)]
    File(#[from] FileModelError),
}

/// A parameter of a model: name, default, description.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ParamInfo {
    /// Name used with `--param name=value`.
    pub name: &'static str,
    /// Default value.
    pub default: f64,
    /// What it is, with units.
    pub description: &'static str,
    /// Whether it must be > 0.
    #[serde(skip)]
    pub positive: bool,
}

/// Description of a built-in model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelInfo {
    /// Name used with `--model`.
    pub name: &'static str,
    /// One-line description.
    pub description: &'static str,
    /// Parameters.
    pub params: Vec<ParamInfo>,
}

const fn param(
    name: &'static str,
    default: f64,
    description: &'static str,
    positive: bool,
) -> ParamInfo {
    ParamInfo {
        name,
        default,
        description,
        positive,
    }
}

fn src_params() -> Vec<ParamInfo> {
    let d = SrcParams::default();
    vec![
        param("m1", d.m1, "mass of link 1 [kg]", true),
        param("m2", d.m2, "mass of link 2 [kg]", true),
        param("l1", d.l1, "length of link 1 [m]", true),
        param(
            "l2",
            d.l2,
            "length of link 2 [m] (drawings only: the dynamics use d2)",
            true,
        ),
        param("d1", d.d1, "joint 1 to centre of mass of link 1 [m]", true),
        param("d2", d.d2, "joint 2 to centre of mass of link 2 [m]", true),
        param("M", d.base_mass, "mass of the base [kg]", true),
        param(
            "I",
            d.base_inertia,
            "moment of inertia of the base [kg m^2]",
            true,
        ),
        param(
            "p3",
            d.p3,
            "angular momentum [kg m^2/s] (0: driftless)",
            false,
        ),
    ]
}

fn chaplygin_params(top: bool) -> Vec<ParamInfo> {
    let mut v = vec![
        param("a", 1.0, "radius of the ball [m]", true),
        param("mT", 2.0, "total mass [kg]", true),
        param(
            "J",
            5.0,
            "locked inertia about the centre, J = diag(J, J, J) [kg m^2]",
            true,
        ),
        param(
            "Jr",
            1.0,
            "rotor axial inertias, M22 = diag(Jr, Jr, Jr) [kg m^2]",
            true,
        ),
        param(
            "g",
            9.81,
            "gravity [m/s^2] (the paper's top results need mT g = 1, i.e. g = 0.5)",
            false,
        ),
    ];
    if top {
        v.push(param(
            "rho3",
            -0.1,
            "centre of mass (0, 0, rho3) relative to the centre [m]",
            false,
        ));
    }
    v
}

/// The parameter values of a model being built, looked up by name.
pub struct Values<'a> {
    info: &'a [ParamInfo],
    values: Vec<f64>,
}

impl Values<'_> {
    /// The value of parameter `name` (its default unless overridden).
    ///
    /// Every builder asks only for the parameters its table row declares, so a
    /// missing name is a defect of the table itself, caught by the registry's
    /// tests (every model builds with its defaults).
    fn get(&self, name: &str) -> f64 {
        let found = self.info.iter().position(|p| p.name == name);
        debug_assert!(
            found.is_some(),
            "the model table reads undeclared parameter '{name}'"
        );
        found.map_or(f64::NAN, |i| self.values[i])
    }
}

/// How a table row builds its model from named parameter values.
type Builder = fn(&Values) -> Result<Model, ModelError>;

/// One row of the model table: the description and how to build it.
struct Entry {
    info: ModelInfo,
    build: Builder,
}

fn src_params_from(v: &Values) -> SrcParams {
    SrcParams {
        m1: v.get("m1"),
        m2: v.get("m2"),
        l1: v.get("l1"),
        l2: v.get("l2"),
        d1: v.get("d1"),
        d2: v.get("d2"),
        base_mass: v.get("M"),
        base_inertia: v.get("I"),
        p3: v.get("p3"),
    }
}

/// The paper's sphere or top with J, Jr, a, mT, g (and rho3 for the top) by name.
fn chaplygin_from(v: &Values, top: bool) -> Result<Model, ModelError> {
    let mut p = if top {
        ChaplyginParams::paper_top()
    } else {
        ChaplyginParams::paper_sphere()
    };
    p.radius = v.get("a");
    p.mass = v.get("mT");
    let j = v.get("J");
    p.inertia = [[j, 0.0, 0.0], [0.0, j, 0.0], [0.0, 0.0, j]];
    if let crate::chaplygin::Actuators::Rotors { inertias, .. } = &mut p.actuators {
        inertias.iter_mut().for_each(|x| *x = v.get("Jr"));
    }
    p.gravity = v.get("g");
    if top {
        p.com = [0.0, 0.0, v.get("rho3")];
    }
    Ok(Model::Chaplygin(Box::new(ChaplyginRobot::new(p)?)))
}

/// The model table: every built-in model with its parameters and builder.
fn table() -> Vec<Entry> {
    let entry = |name, description, params, build| Entry {
        info: ModelInfo {
            name,
            description,
            params,
        },
        build,
    };
    vec![
        entry(
            "src-manipulator",
            "SRC free-floating space manipulator, form (27): q = (theta1, theta2, phi), s = joint velocities",
            src_params(),
            |v| {
                Ok(Model::Src(SrcManipulator::new(
                    src_params_from(v),
                    SrcForm::Relative,
                )))
            },
        ),
        entry(
            "src-manipulator-29",
            "SRC manipulator, form (29): absolute angles (varphi, psi, phi), w = (varphi', psi')",
            src_params(),
            |v| {
                Ok(Model::Src(SrcManipulator::new(
                    src_params_from(v),
                    SrcForm::Absolute,
                )))
            },
        ),
        entry(
            "src-manipulator-30",
            "SRC manipulator, form (30): (alpha, beta, gamma), gamma' = p3 - u2 D cos(alpha)",
            src_params(),
            |v| {
                Ok(Model::Src(SrcManipulator::new(
                    src_params_from(v),
                    SrcForm::Reduced,
                )))
            },
        ),
        entry(
            "unicycle",
            "unicycle x' = v cos(theta), y' = v sin(theta), theta' = omega",
            vec![],
            |_| Ok(Model::Unicycle(Unicycle)),
        ),
        entry(
            "kinematic-car",
            "kinematic car (x, y, theta, steer), theta' = v tan(steer)/L",
            vec![param("L", 1.0, "wheelbase [m]", true)],
            |v| {
                Ok(Model::Car(KinematicCar {
                    wheelbase: v.get("L"),
                }))
            },
        ),
        entry(
            "brockett",
            "Brockett integrator x' = u1, y' = u2, z' = x u2 - y u1",
            vec![],
            |_| Ok(Model::Brockett(Brockett)),
        ),
        entry(
            "chaplygin-sphere",
            "Chaplygin's sphere with three internal rotors (Shen, Schneider, Bloch 2008, Sec. 6.1): q = (quaternion, x1, x2, omega, r, rdot), u = rotor torques",
            chaplygin_params(false),
            |v| chaplygin_from(v, false),
        ),
        entry(
            "chaplygin-top",
            "Chaplygin's top with three internal rotors (Sec. 6.2): the sphere with centre of mass (0, 0, rho3) under gravity g",
            chaplygin_params(true),
            |v| chaplygin_from(v, true),
        ),
        entry(
            "chaplygin-sphere-2rotors",
            "Chaplygin's sphere with two rotors, M12 columns (1, .1, .1), (.1, 1, .1) (Sec. 5.2.1, Appendix 8.2): controllable, planned exactly (--method jacobian)",
            vec![],
            |_| {
                Ok(Model::Chaplygin(Box::new(ChaplyginRobot::new(
                    crate::chaplygin::controllability::two_rotor_sphere(),
                )?)))
            },
        ),
        entry(
            "chaplygin-top-2sliders",
            "Chaplygin's top with two sliders (Sec. 5.3, Case 2; parameters in chaplygin::controllability::two_slider_top)",
            vec![param("g", 9.81, "gravity [m/s^2]", false)],
            |v| {
                let mut p = crate::chaplygin::controllability::two_slider_top();
                p.gravity = v.get("g");
                Ok(Model::Chaplygin(Box::new(ChaplyginRobot::new(p)?)))
            },
        ),
        entry(
            "chained-form",
            "4-state chained form q1' = u1, q2' = u2, q3' = q2 u1, q4' = q3 u1",
            vec![],
            |_| Ok(Model::Chained(ChainedForm)),
        ),
    ]
}

/// Every built-in model.
pub fn models() -> Vec<ModelInfo> {
    table().into_iter().map(|e| e.info).collect()
}

/// A model, built in or read from a file, ready to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub enum Model {
    /// The SRC manipulator in one of its forms.
    Src(SrcManipulator),
    /// The unicycle.
    Unicycle(Unicycle),
    /// The kinematic car.
    Car(KinematicCar),
    /// Brockett's integrator.
    Brockett(Brockett),
    /// The 4-state chained form.
    Chained(ChainedForm),
    /// A model read from a TOML file ([`crate::file_model`]).
    File(Box<FileModel>),
    /// Chaplygin's sphere or top with internal actuators ([`crate::chaplygin`]).
    Chaplygin(Box<ChaplyginRobot>),
}

macro_rules! dispatch {
    ($self:ident, $m:ident => $e:expr) => {
        match $self {
            Model::Src($m) => $e,
            Model::Unicycle($m) => $e,
            Model::Car($m) => $e,
            Model::Brockett($m) => $e,
            Model::Chained($m) => $e,
            Model::File($m) => $e,
            Model::Chaplygin($m) => $e,
        }
    };
}

impl ControlAffine for Model {
    fn nx(&self) -> usize {
        dispatch!(self, m => m.nx())
    }
    fn nu(&self) -> usize {
        dispatch!(self, m => m.nu())
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        dispatch!(self, m => m.fields(q, f, g))
    }
    fn is_angle(&self, i: usize) -> bool {
        dispatch!(self, m => m.is_angle(i))
    }
    fn state_space(&self) -> nonholonomic::system::StateSpace {
        dispatch!(self, m => m.state_space())
    }
    fn depends_on(&self, i: usize) -> bool {
        dispatch!(self, m => m.depends_on(i))
    }
    fn is_driftless(&self) -> bool {
        dispatch!(self, m => m.is_driftless())
    }
    fn state_names(&self) -> Vec<String> {
        dispatch!(self, m => m.state_names())
    }
    fn input_names(&self) -> Vec<String> {
        dispatch!(self, m => m.input_names())
    }
    fn direct_input(&self, j: usize) -> Option<usize> {
        dispatch!(self, m => m.direct_input(j))
    }
}

/// Whether `--model` value `name` names a model file rather than a built-in
/// model: it ends in `.toml` or contains a path separator.
pub fn is_file(name: &str) -> bool {
    name.ends_with(".toml") || name.contains('/') || name.contains(std::path::MAIN_SEPARATOR)
}

/// A model from the text of a model file (`origin` names it in errors),
/// with parameters `overrides`: the loader of [`build`] without the file.
pub fn build_text(
    text: &str,
    origin: &str,
    overrides: &[(String, f64)],
) -> Result<Model, ModelError> {
    if crate::chaplygin::file::is_chaplygin_text(text) {
        let robot = crate::chaplygin::file::from_text(origin, text, overrides)?;
        return Ok(Model::Chaplygin(Box::new(robot)));
    }
    let model = FileModel::from_str(text, origin)?.with_params(overrides)?;
    Ok(Model::File(Box::new(model)))
}

/// The model `name` with parameters `overrides` (`name=value` pairs).
///
/// ```
/// use nonholonomic_models::registry::build;
/// use nonholonomic::system::ControlAffine;
/// let m = build("src-manipulator", &[("p3".into(), 0.2)])?;
/// assert_eq!(m.nx(), 3);
/// assert!(build("src-manipulator", &[("p4".into(), 0.2)]).is_err());
/// # Ok::<(), nonholonomic_models::registry::ModelError>(())
/// ```
pub fn build(name: &str, overrides: &[(String, f64)]) -> Result<Model, ModelError> {
    if is_file(name) {
        if crate::chaplygin::file::is_chaplygin_file(name) {
            let robot = crate::chaplygin::file::load(name, overrides)?;
            return Ok(Model::Chaplygin(Box::new(robot)));
        }
        let model = FileModel::load(name)?.with_params(overrides)?;
        return Ok(Model::File(Box::new(model)));
    }
    let all = table();
    let entry =
        all.iter()
            .find(|e| e.info.name == name)
            .ok_or_else(|| ModelError::UnknownModel {
                name: name.to_string(),
                known: all
                    .iter()
                    .map(|e| e.info.name)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
    let info = &entry.info;
    let mut values: Vec<f64> = info.params.iter().map(|p| p.default).collect();
    for (key, value) in overrides {
        let idx = info
            .params
            .iter()
            .position(|p| p.name == key)
            .ok_or_else(|| ModelError::UnknownParameter {
                model: name.to_string(),
                name: key.clone(),
                known: if info.params.is_empty() {
                    "(none)".to_string()
                } else {
                    info.params
                        .iter()
                        .map(|p| p.name)
                        .collect::<Vec<_>>()
                        .join(", ")
                },
            })?;
        let p = &info.params[idx];
        if !value.is_finite() || (p.positive && *value <= 0.0) {
            return Err(ModelError::InvalidParameter {
                name: key.clone(),
                value: *value,
                reason: if p.positive {
                    "give a finite number > 0".into()
                } else {
                    "give a finite number".into()
                },
            });
        }
        values[idx] = *value;
    }
    (entry.build)(&Values {
        info: &info.params,
        values,
    })
}

/// A built-in task: the model it is posed on, its parameters and the task.
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltinTask {
    /// Model name (or model file path).
    pub model: String,
    /// Parameter overrides of the task (e.g. p₃).
    pub params: Vec<(String, f64)>,
    /// The task.
    pub task: Task,
    /// What the task exercises.
    pub feature: &'static str,
}

fn task(name: &str, start: [f64; 3], goal: [f64; 3]) -> Task {
    Task {
        name: name.to_string(),
        start: start.to_vec(),
        goal: goal.to_vec(),
        horizon: 1.0,
    }
}

/// One row of the task table: name, p₃, start, goal, feature.
type TaskRow = (&'static str, f64, [f64; 3], [f64; 3], &'static str);

/// The SRC planning task set T01–T12 (design note §6), T = 1 s.
pub fn src_tasks() -> Vec<BuiltinTask> {
    let rows: [TaskRow; 12] = [
        (
            "T01",
            0.0,
            [0.0, FRAC_PI_2, 0.0],
            [FRAC_PI_2, FRAC_PI_4, -1.07],
            "",
        ),
        (
            "T02",
            0.0,
            [0.0, FRAC_PI_2, 0.0],
            [0.0, FRAC_PI_2, 0.2],
            "pure base reorientation",
        ),
        (
            "T03",
            0.0,
            [0.0, 0.5, 0.0],
            [0.3, -0.5, -0.14],
            "crosses theta2 = 0",
        ),
        (
            "T04",
            0.0,
            [0.0, 2.6, 0.0],
            [-0.4, 3.7, 0.52],
            "crosses theta2 = pi",
        ),
        (
            "T05",
            0.0,
            [0.0, 0.0, 0.0],
            [1.0, 0.0, -0.81],
            "start and goal on S",
        ),
        (
            "T06",
            0.0,
            [0.0, 0.3, 0.0],
            [2.0, -2.5, -1.05],
            "large, crosses 0",
        ),
        (
            "T07",
            0.2,
            [0.0, FRAC_PI_2, 0.0],
            [FRAC_PI_2, FRAC_PI_4, -0.91],
            "",
        ),
        (
            "T08",
            0.2,
            [0.0, FRAC_PI_2, 0.0],
            [0.0, FRAC_PI_2, 0.0],
            "return against the drift",
        ),
        ("T09", 0.2, [0.0, 0.5, 0.0], [0.3, -0.5, 0.1], "crosses 0"),
        (
            "T10",
            -0.3,
            [0.0, 2.6, 0.2],
            [-0.4, 3.7, 0.06],
            "crosses pi",
        ),
        (
            "T11",
            0.2,
            [0.0, PI, 0.0],
            [0.8, PI, -0.11],
            "start and goal on S",
        ),
        (
            "T12",
            0.5,
            [1.0, 1.0, 1.0],
            [-1.0, -1.0, 3.68],
            "large, crosses 0",
        ),
    ];
    rows.iter()
        .map(|&(name, p3, start, goal, feature)| BuiltinTask {
            model: "src-manipulator".to_string(),
            params: vec![("p3".to_string(), p3)],
            task: task(name, start, goal),
            feature,
        })
        .collect()
}

/// Tasks on the reference models: sideways and parallel-parking motions.
pub fn reference_tasks() -> Vec<BuiltinTask> {
    let t = |model: &str, name: &str, start: Vec<f64>, goal: Vec<f64>, feature| BuiltinTask {
        model: model.to_string(),
        params: vec![],
        task: Task {
            name: name.to_string(),
            start,
            goal,
            horizon: 1.0,
        },
        feature,
    };
    vec![
        t(
            "unicycle",
            "unicycle-sideways",
            vec![0.0; 3],
            vec![0.0, 1.0, 0.0],
            "sideways step",
        ),
        t(
            "kinematic-car",
            "car-parallel-park",
            vec![0.0; 4],
            vec![0.0, 1.0, 0.0, 0.0],
            "parallel parking",
        ),
        t(
            "brockett",
            "brockett-lift",
            vec![0.0; 3],
            vec![0.0, 0.0, 1.0],
            "pure bracket direction",
        ),
        t(
            "chained-form",
            "chained-lift",
            vec![0.0; 4],
            vec![0.0, 0.0, 0.0, 1.0],
            "second-order bracket direction",
        ),
    ]
}

/// Every built-in task, by name.
pub fn builtin_task(name: &str) -> Result<BuiltinTask, ModelError> {
    let all: Vec<BuiltinTask> = src_tasks().into_iter().chain(reference_tasks()).collect();
    let known = all
        .iter()
        .map(|t| t.task.name.clone())
        .collect::<Vec<_>>()
        .join(", ");
    all.into_iter()
        .find(|t| t.task.name.eq_ignore_ascii_case(name))
        .ok_or(ModelError::UnknownTask {
            name: name.to_string(),
            known,
        })
}

/// The default task of a model: T01 for the SRC manipulator forms (mapped into
/// the form's coordinates is not done: T01 is posed in form (27)), the
/// reference task for the others; for a model file, its `[task]` table
/// (`None` also when the file cannot be read: [`build`] reports why).
pub fn default_task(model: &str) -> Option<BuiltinTask> {
    if is_file(model) {
        let file = FileModel::load(model).ok()?;
        return file.task().map(|task| BuiltinTask {
            model: model.to_string(),
            params: vec![],
            task: task.clone(),
            feature: "",
        });
    }
    match model {
        "src-manipulator" => src_tasks().into_iter().next(),
        _ => reference_tasks().into_iter().find(|t| t.model == model),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every row builds with its defaults and with each parameter overridden
    /// (a builder reading an undeclared name trips the debug assertion), and
    /// its fields are finite at the origin (quaternion 1 for Chaplygin).
    #[test]
    fn every_table_row_builds_from_named_parameters() {
        for info in models() {
            let m = build(info.name, &[]).expect("defaults build");
            for p in &info.params {
                let v = if p.default == 0.0 {
                    0.1
                } else {
                    p.default * 1.01
                };
                build(info.name, &[(p.name.to_string(), v)]).expect("override builds");
            }
            let mut q = vec![0.0; m.nx()];
            if info.name.starts_with("chaplygin") {
                q[0] = 1.0;
            }
            let (mut f, mut g) = (vec![0.0_f64; m.nx()], vec![0.0_f64; m.nx() * m.nu()]);
            m.fields(&q, &mut f, &mut g);
            assert!(f.iter().chain(&g).all(|v| v.is_finite()), "{}", info.name);
        }
    }
}
