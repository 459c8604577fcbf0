//! Animations: a plan (or a given control) simulated at the frames' times
//! and turned into scene data ([`crate::scene`]) — the SRC manipulator's
//! base and links in the barycentric frame, a planar robot's ground track,
//! a Chaplygin maneuver's magnified body axes, ground track and z(t) —
//! with the plan's obstacles and bounds in the ground plane
//! ([`crate::obstacles`]).

use nonholonomic::param::Control;
use nonholonomic::plan::{Bound, PlanStatus};
use nonholonomic::sim::{self, IntegratorOptions, Trajectory};
use serde::{Deserialize, Serialize};

use super::plan::{PlanMethod, PlanRequest};
use super::{ApiError, Model, Result};
use crate::chaplygin::POS;
use crate::obstacles;
use crate::registry;
use crate::scene::{self, ManeuverGoal, ManeuverView, Obstacle, Point, Scene};

/// At least this many trajectory intervals are simulated for a maneuver, so
/// that trails and curves are smooth whatever the number of frames.
const FINE_INTERVALS: usize = 480;

/// What to animate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnimateRequest {
    /// The plan whose motion is drawn (its task or maneuver and options).
    pub plan: PlanRequest,
    /// Draw this control instead of planning (kinematic models), from
    /// `plan.start` or the default task's start.
    pub control: Option<Control>,
    /// The planner (Chaplygin models: `perturbation` by default, or
    /// `jacobian` — the default when the plan has limits, its model file's
    /// included; kinematic models:
    /// the plan's own).
    pub method: Option<PlanMethod>,
    /// Number of frames (≥ 2).
    pub frames: usize,
}

impl Default for AnimateRequest {
    fn default() -> Self {
        Self {
            plan: PlanRequest::default(),
            control: None,
            method: None,
            frames: 60,
        }
    }
}

/// Scene data to render.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[allow(clippy::large_enum_variant)]
pub enum Picture {
    /// Frames of primitives (mechanisms, ground tracks).
    Scene(Scene),
    /// A Chaplygin maneuver view.
    Maneuver(ManeuverView),
}

/// An animation ready to render, with what it shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Animation {
    /// The scene data.
    pub picture: Picture,
    /// Its title.
    pub title: String,
    /// The status of the plan drawn (`None` for a given control).
    pub status: Option<PlanStatus>,
    /// A remark for the reader (magnification, end error), if any.
    pub note: Option<String>,
}

impl Animation {
    /// Whether the plan drawn reached its goal (or was given, or approximate).
    pub fn succeeded(&self) -> bool {
        self.status
            .is_none_or(|s| s.is_success() || s == PlanStatus::Approximate)
    }
}

impl Model {
    /// Plan (or take a given control), simulate at the frames' times and build
    /// the drawing of the motion.
    pub fn animate(&self, req: &AnimateRequest) -> Result<Animation> {
        if req.frames < 2 {
            return Err(ApiError::field("frames", "must be at least 2"));
        }
        super::count_ok("frames", req.frames, super::MAX_FRAMES)?;
        let Some(robot) = self.robot() else {
            return self.animate_task(req);
        };
        if req.control.is_some() || req.plan.task.is_some() || req.plan.start.is_some() {
            return Err(ApiError::Request(
                "the Chaplygin models animate a maneuver from rest: give `zf` and `xf` (not a `task`, `control` or `start`)"
                    .into(),
            ));
        }
        // Limits are honoured by the exact planner only.
        let limited = !self
            .constraints(&req.plan.bounds, &req.plan.constraints)?
            .is_empty();
        let method = req.method.unwrap_or(if limited {
            PlanMethod::Jacobian
        } else {
            PlanMethod::Perturbation
        });
        if method == PlanMethod::Perturbation && req.plan.maneuver.initial.is_some() {
            return Err(ApiError::Request(
                "`initial` is an option of `method` jacobian".into(),
            ));
        }
        let intervals = req.frames - 1;
        let step = FINE_INTERVALS.div_ceil(intervals);
        let outcome = self.plan(&PlanRequest {
            method,
            samples: intervals * step,
            trajectory: true,
            ..req.plan.clone()
        })?;
        let super::PlanOutcome::Maneuver(p) = &outcome else {
            return Err(ApiError::Request(
                "a Chaplygin model plans maneuvers".into(),
            ));
        };
        let tr = p
            .sampled
            .as_ref()
            .and_then(|s| s.model_trajectory.as_ref())
            .ok_or_else(|| ApiError::Request("the plan returned no motion".into()))?;
        let label = if p.plan.is_some() {
            "perturbative plan (Sec. 6), simulated on the full dynamics".to_string()
        } else {
            format!(
                "exact plan ({}, Jacobian pseudoinverse, {} harmonics)",
                p.status.as_str(),
                p.harmonics.unwrap_or(0)
            )
        };
        let params = self
            .params
            .0
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>();
        let title = format!(
            "{}{} — {label}",
            self.name,
            if params.is_empty() {
                String::new()
            } else {
                format!(" ({})", params.join(", "))
            }
        );
        let goal = ManeuverGoal { z: p.zf, x: p.xf };
        let mut view = scene::chaplygin_view(robot, tr, [1.0, 0.0, 0.0, 0.0], Some(goal), step)?;
        (view.obstacles, view.bounds) = self.ground_limits(req, [POS, POS + 1], tr, &view.x)?;
        view.title = title.clone();
        view.subtitle = format!(
            "maneuver from rest: zf = ({}, {}, {}) rad, xf = ({}, {}) m; reached |(z, x)(T) − (zf, xf)| = {:.2e}",
            p.zf[0], p.zf[1], p.zf[2], p.xf[0], p.xf[1], p.configuration_error
        );
        let note = format!(
            "rotation drawn magnified ×{}; end error {:.2e}",
            view.magnification, p.configuration_error
        );
        Ok(Animation {
            picture: Picture::Maneuver(view),
            title,
            status: Some(p.status),
            note: Some(note),
        })
    }

    /// The plan's obstacles and bounds in the plane of states `plane`, for
    /// a drawing of `path` (the drawn (qᵢ, qⱼ) of `traj`); the other states
    /// are held at the start.
    fn ground_limits(
        &self,
        req: &AnimateRequest,
        plane: [usize; 2],
        traj: &Trajectory,
        path: &[Point],
    ) -> Result<(Vec<Obstacle>, Vec<Bound>)> {
        let limits = self.constraints(&req.plan.bounds, &req.plan.constraints)?;
        Ok(match traj.q.first() {
            Some(start) => obstacles::plane_limits(&limits, plane, start, path),
            None => (Vec::new(), Vec::new()),
        })
    }

    fn animate_task(&self, req: &AnimateRequest) -> Result<Animation> {
        req.plan.maneuver.reject()?;
        if req.method.is_some() {
            return Err(ApiError::field(
                "method",
                "is an option of the Chaplygin models (chaplygin-sphere, chaplygin-top)",
            ));
        }
        let intervals = req.frames - 1;
        let (traj, label, status) = match &req.control {
            Some(c) => {
                let start = match &req.plan.start {
                    Some(s) => s.clone(),
                    None => self.default_start("start")?,
                };
                self.check_state("start", &start)?;
                let param = c.validate(self.nu())?;
                let traj = sim::simulate(
                    &self.system,
                    &param,
                    &c.lambda(),
                    &start,
                    intervals,
                    &IntegratorOptions::default(),
                )?;
                (traj, "given control".to_string(), None)
            }
            None => {
                let outcome = self.plan(&PlanRequest {
                    samples: intervals,
                    trajectory: true,
                    ..req.plan.clone()
                })?;
                let super::PlanOutcome::Task(p) = outcome else {
                    return Err(ApiError::Request("a kinematic model plans tasks".into()));
                };
                let traj = p
                    .sampled
                    .map(|s| s.trajectory)
                    .ok_or_else(|| ApiError::Request("the plan returned no motion".into()))?;
                (
                    traj,
                    format!("task {} ({})", p.task, p.status.as_str()),
                    Some(p.status),
                )
            }
        };
        let title = format!("{} — {label}", self.name);
        let frames = match &self.system {
            registry::Model::Src(m) => scene::src_frames(m, &traj)?,
            _ => {
                let mut s = scene::planar_frames(&traj)?;
                (s.obstacles, s.bounds) = self.ground_limits(req, [0, 1], &traj, &s.trace)?;
                s
            }
        };
        Ok(Animation {
            picture: Picture::Scene(frames.titled(title.clone())),
            title,
            status,
            note: None,
        })
    }
}
