//! Scene data: what a drawing of a motion needs, as plain data in world
//! coordinates, independent of model kinds and of any plotting library.
//!
//! A [`Scene`] is a sequence of [`Frame`]s, each a list of [`Primitive`]s
//! (polygons, links, segments, points, labels) in world coordinates, plus
//! the path of a traced point. A [`ManeuverView`] is the three-view picture
//! of a Chaplygin sphere/top maneuver (magnified body axes, ground track of
//! the contact point, exponential coordinates z(t)). The builders here take
//! the model structs and compute the drawing's kinematics; a renderer (the
//! `nonholonomic-viz` crate) only draws what they give.

use nonholonomic::plan::Bound;
use nonholonomic::sim::Trajectory;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::chaplygin::{ChaplyginRobot, POS, rotation};
use crate::src_manipulator::SrcManipulator;

/// A point in world coordinates \[m\].
pub type Point = [f64; 2];

/// Errors in building scene data.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    /// The trajectory has no samples.
    #[error("the trajectory is empty")]
    EmptyTrajectory,
    /// A state has fewer coordinates than the drawing needs.
    #[error("a state has {found} coordinates, the drawing needs at least {needed}")]
    ShortState {
        /// Coordinates the drawing needs.
        needed: usize,
        /// Coordinates found.
        found: usize,
    },
    /// A coordinate that is not a finite number.
    #[error("the trajectory has a coordinate that is not finite at t = {t}")]
    NotFinite {
        /// The sample time.
        t: f64,
    },
}

/// One drawing primitive, in world coordinates \[m\].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Primitive {
    /// A closed, filled outline of a rigid body.
    Polygon {
        /// The corners, in order.
        points: Vec<Point>,
    },
    /// A link of an arm: a thick line from the joint `from` (drawn as a
    /// dot) to `to`.
    Link {
        /// The joint end.
        from: Point,
        /// The far end.
        to: Point,
    },
    /// A thin line segment.
    Segment {
        /// One end.
        from: Point,
        /// The other end.
        to: Point,
    },
    /// A marked point (e.g. a fixed centre of mass).
    Marker {
        /// Where.
        at: Point,
    },
    /// A text label with its lower-left corner at `at`.
    Label {
        /// Where.
        at: Point,
        /// The text.
        text: String,
    },
}

/// The forbidden region {h < 0} of a path constraint h(q) ≥ 0 that reads
/// only the two coordinates a drawing shows (see [`crate::obstacles`]), in
/// the drawing's world coordinates. Renderers fill it light red with a
/// darker outline under the motion, keyed "obstacle (h < 0)".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// The constraint's name.
    pub name: String,
    /// Its expression h.
    pub text: String,
    /// Closed rings (the last corner joins the first) bounding the region:
    /// counterclockwise around it, clockwise around an allowed hole in it.
    pub polygons: Vec<Vec<Point>>,
    /// The window `[x0, x1, y0, y1]` h was sampled in: a ring touching its
    /// border is cut there (the region goes on beyond it).
    pub window: [f64; 4],
}

/// One frame of a [`Scene`]: the primitives at time `t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// The time \[s\].
    pub t: f64,
    /// What to draw.
    pub primitives: Vec<Primitive>,
}

/// A planar motion to draw: frames, the path of a traced point (one point
/// per frame) and the axis labels with units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The title (set by the caller; the builders leave it empty).
    pub title: String,
    /// Label of the horizontal axis, with its unit.
    pub x_label: String,
    /// Label of the vertical axis, with its unit.
    pub y_label: String,
    /// The frames, in time order.
    pub frames: Vec<Frame>,
    /// The traced point in each frame (the same length as `frames`).
    pub trace: Vec<Point>,
    /// What the traced point is (for a key), if anything.
    pub trace_label: Option<String>,
    /// The plan's obstacles in this plane (a static layer under every
    /// frame; empty for none or for a drawing that is not of two states).
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// The plan's bounds on the drawn coordinates, `index` 0 on the
    /// horizontal axis, 1 on the vertical one (drawn as dashed lines).
    #[serde(default)]
    pub bounds: Vec<Bound>,
}

impl Scene {
    /// The scene with `title`.
    pub fn titled(mut self, title: impl Into<String>) -> Self {
        self.title = title.into();
        self
    }
}

/// Side of the drawn SRC base square \[m\] (the paper gives no base size).
pub const SRC_BASE_SIDE: f64 = 0.4;

/// Positions of the SRC manipulator's parts in the barycentric frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SrcPose {
    /// Centre of the base (joint 1) \[m\].
    pub base: Point,
    /// Joint 2, at distance l₁ from joint 1 along link 1 \[m\].
    pub joint2: Point,
    /// The end effector, at distance l₂ from joint 2 along link 2 \[m\].
    pub tip: Point,
    /// Base attitude φ \[rad\].
    pub base_angle: f64,
}

fn dir(a: f64) -> Point {
    [a.cos(), a.sin()]
}

/// The forward kinematics of the SRC manipulator at `q` (coordinates of its
/// form) in the barycentric frame: the centre of mass of the base (mass M at
/// its centre), link 1 (m₁ at d₁ from joint 1) and link 2 (m₂ at d₂ from
/// joint 2) is the origin; the link lengths are the parameters l₁ and l₂.
pub fn src_pose(m: &SrcManipulator, q: &[f64]) -> Result<SrcPose, SceneError> {
    let [phi, varphi, psi] = m.absolute_angles(q).ok_or(SceneError::ShortState {
        needed: 3,
        found: q.len(),
    })?;
    let p = &m.params;
    let (e1, e2) = (dir(varphi), dir(psi));
    let total = p.base_mass + p.m1 + p.m2;
    let base =
        [0, 1].map(|k| -(p.m1 * p.d1 * e1[k] + p.m2 * (p.l1 * e1[k] + p.d2 * e2[k])) / total);
    let joint2 = [0, 1].map(|k| base[k] + p.l1 * e1[k]);
    let tip = [0, 1].map(|k| joint2[k] + p.l2 * e2[k]);
    Ok(SrcPose {
        base,
        joint2,
        tip,
        base_angle: phi,
    })
}

fn check_finite(t: f64, q: &[f64]) -> Result<(), SceneError> {
    if q.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SceneError::NotFinite { t })
    }
}

/// The SRC manipulator along `traj`, one frame per sample, in the
/// barycentric frame: the base as a square of side [`SRC_BASE_SIDE`], the
/// two links (lengths from the parameters), the fixed centre of mass, and
/// the end effector's path.
pub fn src_frames(m: &SrcManipulator, traj: &Trajectory) -> Result<Scene, SceneError> {
    if traj.q.is_empty() {
        return Err(SceneError::EmptyTrajectory);
    }
    let h = SRC_BASE_SIDE / 2.0;
    let mut frames = Vec::with_capacity(traj.q.len());
    let mut trace = Vec::with_capacity(traj.q.len());
    for (t, q) in traj.t.iter().zip(&traj.q) {
        check_finite(*t, q)?;
        let pose = src_pose(m, q)?;
        let (c, s) = (pose.base_angle.cos(), pose.base_angle.sin());
        let square = [[-h, -h], [h, -h], [h, h], [-h, h]]
            .iter()
            .map(|[x, y]| [pose.base[0] + c * x - s * y, pose.base[1] + s * x + c * y])
            .collect();
        frames.push(Frame {
            t: *t,
            primitives: vec![
                Primitive::Polygon { points: square },
                Primitive::Link {
                    from: pose.base,
                    to: pose.joint2,
                },
                Primitive::Link {
                    from: pose.joint2,
                    to: pose.tip,
                },
                Primitive::Marker { at: [0.0, 0.0] },
            ],
        });
        trace.push(pose.tip);
    }
    Ok(Scene {
        title: String::new(),
        x_label: "x [m], barycentric frame (×: centre of mass; red: end-effector path)".into(),
        y_label: "y [m]".into(),
        frames,
        trace,
        trace_label: Some("end effector path".into()),
        obstacles: Vec::new(),
        bounds: Vec::new(),
    })
}

/// A planar robot along `traj`: a triangle at (x, y) = (q₀, q₁) pointing
/// along θ = q₂ (0 when the state has two coordinates), sized to 6 % of the
/// motion's extent, and the path of (x, y). Fits the unicycle, the
/// kinematic car and other models whose first coordinates are a position.
pub fn planar_frames(traj: &Trajectory) -> Result<Scene, SceneError> {
    if traj.q.is_empty() {
        return Err(SceneError::EmptyTrajectory);
    }
    for (t, q) in traj.t.iter().zip(&traj.q) {
        check_finite(*t, q)?;
        if q.len() < 2 {
            return Err(SceneError::ShortState {
                needed: 2,
                found: q.len(),
            });
        }
    }
    let (lo, hi) = traj
        .q
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q[0].min(q[1])), b.max(q[0].max(q[1])))
        });
    let size = ((hi - lo) * 0.06).max(0.05);
    let mut frames = Vec::with_capacity(traj.q.len());
    let mut trace = Vec::with_capacity(traj.q.len());
    for (t, q) in traj.t.iter().zip(&traj.q) {
        let (x, y) = (q[0], q[1]);
        let th = q.get(2).copied().unwrap_or(0.0);
        let (c, s) = (th.cos(), th.sin());
        let tri = [[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]
            .iter()
            .map(|[a, b]| [x + size * (a * c - b * s), y + size * (a * s + b * c)])
            .collect();
        frames.push(Frame {
            t: *t,
            primitives: vec![Primitive::Polygon { points: tri }],
        });
        trace.push([x, y]);
    }
    Ok(Scene {
        title: String::new(),
        x_label: "x [m]".into(),
        y_label: "y [m]".into(),
        frames,
        trace,
        trace_label: Some("path".into()),
        obstacles: Vec::new(),
        bounds: Vec::new(),
    })
}

/// The largest drawn rotation angle M·|z| \[rad\] of a [`ManeuverView`]: the
/// magnification M is the largest of 1, 2, 5, 10, 20, ... that keeps it.
pub const DRAWN_ANGLE: f64 = 1.0;

/// The goal of a planned maneuver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ManeuverGoal {
    /// Goal attitude zf = log(R(0)ᵀ R(T)) \[rad\].
    pub z: [f64; 3],
    /// Goal contact point xf \[m\].
    pub x: [f64; 2],
}

/// A Chaplygin sphere/top maneuver prepared for drawing: the attitude (body
/// axes, magnified), the ground track of the contact point and z(t).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManeuverView {
    /// Sample times \[s\].
    pub t: Vec<f64>,
    /// z(t) = log(R(0)ᵀ R(t)) \[rad\].
    pub z: Vec<[f64; 3]>,
    /// Contact point x(t) \[m\].
    pub x: Vec<[f64; 2]>,
    /// The goal of a planned maneuver.
    pub goal: Option<ManeuverGoal>,
    /// Radius a of the ball \[m\].
    pub radius: f64,
    /// Magnification M of the drawn rotation: the axes drawn are those of
    /// R(0) exp(M ẑ(t)).
    pub magnification: f64,
    /// The drawn body axes (R(0) exp(M ẑ) eᵢ, unit vectors in the spatial
    /// frame) at each sample.
    pub axes: Vec<[[f64; 3]; 3]>,
    /// The drawn body axes at the goal.
    pub goal_axes: Option<[[f64; 3]; 3]>,
    /// The samples drawn as animation frames (indices into `t`).
    pub frames: Vec<usize>,
    /// Title line (set by the caller).
    pub title: String,
    /// A second line under the title (set by the caller).
    pub subtitle: String,
    /// The plan's obstacles in the ground plane (x1, x2) \[m\], drawn under
    /// the ground track (set by the caller; see [`crate::obstacles`]).
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// The plan's bounds on x1 (`index` 0) and x2 (`index` 1) \[m\].
    #[serde(default)]
    pub bounds: Vec<Bound>,
}

/// The body axes R eᵢ (the columns of R) of the attitude exp(M ẑ) after `start`.
fn drawn_axes(start: &[f64; 4], z: &[f64; 3], mag: f64) -> [[f64; 3]; 3] {
    let q = rotation::quat_mul(start, &rotation::quat_exp(&z.map(|v| v * mag)));
    let r = rotation::quat_to_matrix(&q);
    [0, 1, 2].map(|i| [r[0][i], r[1][i], r[2][i]])
}

/// The largest of 1, 2, 5, 10, 20, ... with `mag * zmax <= DRAWN_ANGLE`
/// (to a relative 1e-6, so that sampling does not change it), at most 5e6.
pub fn magnification(zmax: f64) -> f64 {
    let mut best = 1.0;
    for e in 0..7 {
        for m in [1.0, 2.0, 5.0] {
            let v = m * 10f64.powi(e);
            if v * zmax <= DRAWN_ANGLE * (1.0 + 1e-6) {
                best = v;
            }
        }
    }
    best
}

fn norm3(v: &[f64; 3]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// The maneuver `traj` of `robot` from the attitude quaternion `start`,
/// towards `goal` if planned; every `step`-th sample (and the last) is an
/// animation frame.
pub fn chaplygin_view(
    robot: &ChaplyginRobot,
    traj: &Trajectory,
    start: [f64; 4],
    goal: Option<ManeuverGoal>,
    step: usize,
) -> Result<ManeuverView, SceneError> {
    let n = traj.q.len();
    if n == 0 || traj.t.len() != n {
        return Err(SceneError::EmptyTrajectory);
    }
    for (t, q) in traj.t.iter().zip(&traj.q) {
        check_finite(*t, q)?;
        if q.len() < POS + 2 {
            return Err(SceneError::ShortState {
                needed: POS + 2,
                found: q.len(),
            });
        }
    }
    let z: Vec<[f64; 3]> = traj
        .q
        .iter()
        .map(|q| robot.exponential_coordinates(q, &start))
        .collect();
    let zmax = z
        .iter()
        .chain(goal.as_ref().map(|g| &g.z))
        .map(norm3)
        .fold(0.0, f64::max);
    let mag = magnification(zmax);
    let axes = z.iter().map(|z| drawn_axes(&start, z, mag)).collect();
    let mut frames: Vec<usize> = (0..n).step_by(step.max(1)).collect();
    if frames.last() != Some(&(n - 1)) {
        frames.push(n - 1);
    }
    Ok(ManeuverView {
        t: traj.t.clone(),
        x: traj.q.iter().map(|q| [q[POS], q[POS + 1]]).collect(),
        z,
        goal,
        radius: robot.params().radius,
        magnification: mag,
        axes,
        goal_axes: goal.map(|g| drawn_axes(&start, &g.z, mag)),
        frames,
        title: String::new(),
        subtitle: String::new(),
        obstacles: Vec::new(),
        bounds: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::src_manipulator::{SrcForm, SrcParams};

    fn traj(q: Vec<Vec<f64>>) -> Trajectory {
        let n = q.len();
        Trajectory {
            t: (0..n).map(|k| k as f64 * 0.1).collect(),
            u: vec![vec![0.0; 2]; n],
            q,
        }
    }

    fn dist(a: Point, b: Point) -> f64 {
        (a[0] - b[0]).hypot(a[1] - b[1])
    }

    #[test]
    fn src_link_endpoints_are_the_forward_kinematics_with_the_parameters_lengths() {
        let params = SrcParams {
            l1: 0.8,
            l2: 0.45,
            ..SrcParams::default()
        };
        let m = SrcManipulator::new(params, SrcForm::Relative);
        let q = vec![0.3, 1.1, -0.4];
        let scene = src_frames(&m, &traj(vec![q.clone(), vec![0.0, 0.0, 0.0]])).expect("scene");
        let links: Vec<(Point, Point)> = scene.frames[0]
            .primitives
            .iter()
            .filter_map(|p| match p {
                Primitive::Link { from, to } => Some((*from, *to)),
                _ => None,
            })
            .collect();
        assert_eq!(links.len(), 2);
        // Independent forward kinematics: joint 1 at r0, joint 2 at
        // r0 + l1 e(φ+θ1), tip at joint 2 + l2 e(φ+θ1+θ2), with r0 such
        // that the centre of mass is the origin.
        let (th1, th2, phi) = (q[0], q[1], q[2]);
        let (a1, a2) = (phi + th1, phi + th1 + th2);
        let p = params;
        let total = p.base_mass + p.m1 + p.m2;
        let r0 = [
            -(p.m1 * p.d1 * a1.cos() + p.m2 * (p.l1 * a1.cos() + p.d2 * a2.cos())) / total,
            -(p.m1 * p.d1 * a1.sin() + p.m2 * (p.l1 * a1.sin() + p.d2 * a2.sin())) / total,
        ];
        let j2 = [r0[0] + 0.8 * a1.cos(), r0[1] + 0.8 * a1.sin()];
        let tip = [j2[0] + 0.45 * a2.cos(), j2[1] + 0.45 * a2.sin()];
        assert!(dist(links[0].0, r0) < 1e-15 && dist(links[0].1, j2) < 1e-15);
        assert!(dist(links[1].0, j2) < 1e-15 && dist(links[1].1, tip) < 1e-15);
        assert!((dist(links[0].0, links[0].1) - 0.8).abs() < 1e-15);
        assert!((dist(links[1].0, links[1].1) - 0.45).abs() < 1e-15);
        assert!(dist(scene.trace[0], tip) < 1e-15);
        // The barycentre is the origin.
        let com: Vec<f64> = (0..2)
            .map(|k| {
                let e1 = [a1.cos(), a1.sin()][k];
                let e2 = [a2.cos(), a2.sin()][k];
                p.base_mass * r0[k] + p.m1 * (r0[k] + p.d1 * e1) + p.m2 * (j2[k] + p.d2 * e2)
            })
            .collect();
        assert!(com.iter().all(|c| c.abs() < 1e-14), "{com:?}");
    }

    #[test]
    fn the_default_link_2_is_the_papers_and_every_form_draws_the_same_pose() {
        assert_eq!(SrcParams::default().l2, 0.6);
        let rel = SrcManipulator::new(SrcParams::default(), SrcForm::Relative);
        let abs = SrcManipulator::new(SrcParams::default(), SrcForm::Absolute);
        let red = SrcManipulator::new(SrcParams::default(), SrcForm::Reduced);
        let (th1, th2, phi) = (0.3, 1.1, -0.4);
        let (varphi, psi) = (phi + th1, phi + th1 + th2);
        let k = red.coefficients();
        let gamma = k.i * phi + k.b * varphi + k.c * psi;
        let a = src_pose(&rel, &[th1, th2, phi]).expect("pose");
        let b = src_pose(&abs, &[varphi, psi, phi]).expect("pose");
        let c = src_pose(&red, &[psi - varphi, psi + varphi, gamma]).expect("pose");
        for other in [b, c] {
            assert!(dist(a.tip, other.tip) < 1e-14 && dist(a.joint2, other.joint2) < 1e-14);
            assert!((a.base_angle - other.base_angle).abs() < 1e-14);
        }
    }

    #[test]
    fn bad_trajectories_are_errors_not_panics() {
        let m = SrcManipulator::new(SrcParams::default(), SrcForm::Relative);
        assert_eq!(
            src_frames(&m, &traj(vec![])),
            Err(SceneError::EmptyTrajectory)
        );
        assert!(matches!(
            src_frames(&m, &traj(vec![vec![0.0, 1.0]])),
            Err(SceneError::ShortState {
                needed: 3,
                found: 2
            })
        ));
        assert!(matches!(
            planar_frames(&traj(vec![vec![f64::NAN, 0.0]])),
            Err(SceneError::NotFinite { .. })
        ));
        assert!(matches!(
            planar_frames(&traj(vec![vec![1.0]])),
            Err(SceneError::ShortState { .. })
        ));
    }

    #[test]
    fn planar_frames_follow_the_position_and_serialize() {
        let s = planar_frames(&traj(vec![vec![0.0, 0.0, 0.0], vec![1.0, 2.0, 0.5]]))
            .expect("scene")
            .titled("unicycle");
        assert_eq!(s.trace, vec![[0.0, 0.0], [1.0, 2.0]]);
        assert_eq!(s.frames.len(), 2);
        let json = serde_json::to_string(&s).expect("json");
        let back: Scene = serde_json::from_str(&json).expect("back");
        // (serde_json's default float parsing may differ in the last bit.)
        assert_eq!(
            (back.frames.len(), back.trace, back.title),
            (2, s.trace, s.title)
        );
    }

    #[test]
    fn magnification_is_1_2_5_times_a_power_of_ten() {
        assert_eq!(magnification(0.12), 5.0);
        assert_eq!(magnification(0.05), 20.0);
        assert_eq!(magnification(2.0), 1.0);
    }
}
