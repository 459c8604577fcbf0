//! Simulation of a control: q' = f(q) + G(q)u(t) from a start state, or a
//! Chaplygin maneuver's torques (or its perturbative plan).

use std::fmt;

use nonholonomic::param::Control;
use nonholonomic::sim::{self, IntegratorOptions, Trajectory};
use serde::{Deserialize, Serialize};

use super::maneuver::{self, ManeuverSimulation, ManeuverSpec};
use super::plan::fmt_vec;
use super::series::Sampled;
use super::{ApiError, Model, Params, Result};

/// What to simulate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimulateRequest {
    /// Start state (default: the model's default task start; Chaplygin: rest
    /// at the identity attitude).
    pub start: Option<Vec<f64>>,
    /// The control (Chaplygin models: optional, default the perturbative plan
    /// of `maneuver`).
    pub control: Option<Control>,
    /// Chaplygin models without a control: the maneuver whose perturbative
    /// plan is simulated.
    pub maneuver: ManeuverSpec,
    /// Integrator tolerance (rtol = atol).
    pub rtol: f64,
    /// Number of samples.
    pub samples: usize,
    /// Sample the motion at these times (non-decreasing, within [0, T])
    /// instead of `samples` equally spaced ones; the integration still runs
    /// to T, so `final_state` is q(T).
    pub times: Option<Vec<f64>>,
    /// Return the sampled motion (for files and pictures).
    pub trajectory: bool,
}

impl Default for SimulateRequest {
    fn default() -> Self {
        Self {
            start: None,
            control: None,
            maneuver: ManeuverSpec::default(),
            rtol: 1e-12,
            samples: 200,
            times: None,
            trajectory: false,
        }
    }
}

/// A simulation of a control (`simulate --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Simulation {
    /// Model name.
    pub model: String,
    /// Parameter overrides.
    pub params: Params,
    /// Start state.
    pub start: Vec<f64>,
    /// Horizon (s).
    pub horizon: f64,
    /// State names.
    pub state_names: Vec<String>,
    /// q(T).
    pub final_state: Vec<f64>,
    /// ∫|u|²dt.
    pub control_energy: f64,
    /// The control simulated.
    pub control: Control,
    /// The sampled motion (not serialized).
    #[serde(skip)]
    pub sampled: Option<Sampled>,
}

/// The outcome of [`Model::simulate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SimulateOutcome {
    /// A control on a kinematic model.
    Control(Simulation),
    /// A Chaplygin maneuver.
    Maneuver(ManeuverSimulation),
}

impl SimulateOutcome {
    /// The sampled motion, when asked for.
    pub fn sampled(&self) -> Option<&Sampled> {
        match self {
            Self::Control(s) => s.sampled.as_ref(),
            Self::Maneuver(s) => s.sampled.as_ref(),
        }
    }

    /// The final state in the model's coordinates.
    pub fn final_state(&self) -> &[f64] {
        match self {
            Self::Control(s) => &s.final_state,
            Self::Maneuver(s) => &s.final_state,
        }
    }
}

impl fmt::Display for SimulateOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Control(s) => {
                let names = s.state_names.join(", ");
                writeln!(
                    f,
                    "nonholonomic simulate: {} under a {} control on [0, {}] s",
                    s.model,
                    s.control.spec.name(),
                    s.control.horizon
                )?;
                writeln!(f, "  start ({names}) = {}", fmt_vec(&s.start))?;
                writeln!(f, "  final ({names}) = {}", fmt_vec(&s.final_state))?;
                write!(f, "  control energy = {:.6}", s.control_energy)
            }
            Self::Maneuver(s) => s.fmt(f),
        }
    }
}

impl Model {
    /// Simulate a control from a start state (Chaplygin models: also the
    /// perturbative plan of a maneuver when no control is given).
    pub fn simulate(&self, req: &SimulateRequest) -> Result<SimulateOutcome> {
        if let Some(robot) = self.robot() {
            return Ok(SimulateOutcome::Maneuver(maneuver::simulate(
                self, robot, req,
            )?));
        }
        req.maneuver.reject()?;
        let start = match &req.start {
            Some(s) => s.clone(),
            None => self.default_start("start")?,
        };
        self.check_state("start", &start)?;
        super::rtol_ok(req.rtol)?;
        let control = req.control.as_ref().ok_or_else(|| {
            ApiError::field(
                "control",
                "is needed: give the control (a control object, like the \"control\" object of a plan's JSON output)",
            )
        })?;
        if !(control.horizon.is_finite() && control.horizon > 0.0) {
            return Err(ApiError::field(
                "horizon",
                format!("{} must be a finite number > 0 (seconds)", control.horizon),
            ));
        }
        let param = control.validate(self.nu())?;
        let lambda = control.lambda();
        let opts = IntegratorOptions {
            rtol: req.rtol,
            atol: req.rtol,
            ..IntegratorOptions::default()
        };
        let times = SampleTimes::new(req, control.horizon)?;
        let traj = sim::simulate_at(&self.system, &param, &lambda, &start, &times.times, &opts)?;
        let (final_state, traj) = times.split(traj);
        let sampled = req.trajectory.then(|| {
            // A model file's own limits, drawn (a simulation enforces none).
            let limits = self
                .constraints(&super::BoundsSpec::new(), &[])
                .unwrap_or_default();
            Sampled::plain(
                format!("{} — simulation over [0, {}] s", self.name, control.horizon),
                &self.system,
                traj.clone(),
                None,
            )
            .with_limits(&limits)
        });
        Ok(SimulateOutcome::Control(Simulation {
            model: self.name.clone(),
            params: self.params.clone(),
            start,
            horizon: control.horizon,
            state_names: self.state_names(),
            final_state,
            control_energy: param.energy(&lambda),
            control: control.clone(),
            sampled,
        }))
    }
}

/// The times a simulation stops at: the requested ones (or `samples + 1`
/// equally spaced), with T appended when they end earlier, so that the
/// final state is always q(T).
pub(crate) struct SampleTimes {
    /// The integrator's stops.
    pub times: Vec<f64>,
    /// Whether T was appended (and is dropped from the samples).
    appended: bool,
}

impl SampleTimes {
    /// Validate `req.times` (or `req.samples`) against the horizon `t_end`.
    pub fn new(req: &SimulateRequest, t_end: f64) -> Result<Self> {
        let Some(given) = &req.times else {
            super::count_ok("samples", req.samples, super::MAX_SAMPLES)?;
            return Ok(Self {
                times: sim::uniform_times(t_end, req.samples),
                appended: false,
            });
        };
        super::count_ok("times", given.len(), super::MAX_SAMPLES)?;
        if let Some(t) = given
            .iter()
            .find(|t| !(t.is_finite() && (0.0..=t_end * (1.0 + 1e-12)).contains(*t)))
        {
            return Err(ApiError::field(
                "times",
                format!("contains {t}, outside [0, {t_end}] (the horizon); give times in [0, T]"),
            ));
        }
        if given.windows(2).any(|w| w[1] < w[0]) {
            return Err(ApiError::field("times", "must be sorted (non-decreasing)"));
        }
        let mut times: Vec<f64> = given.iter().map(|t| t.min(t_end)).collect();
        let appended = times.last().is_none_or(|t| *t < t_end);
        if appended {
            times.push(t_end);
        }
        Ok(Self { times, appended })
    }

    /// q(T) and the trajectory at the requested times.
    pub fn split(&self, mut traj: Trajectory) -> (Vec<f64>, Trajectory) {
        let last = traj.final_state().to_vec();
        if self.appended {
            traj.t.pop();
            traj.q.pop();
            traj.u.pop();
        }
        (last, traj)
    }
}
