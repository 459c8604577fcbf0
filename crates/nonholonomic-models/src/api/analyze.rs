//! Analysis: for kinematic models the Lie-algebraic tests of seed 001 (Hall
//! brackets, growth vector, LARC, accessibility, E and S, Theorem 1); for the
//! Chaplygin models the configuration controllability of Shen–Schneider–Bloch
//! Sec. 5 (symmetric products, fibre accessibility, the Appendix tests), the
//! question those mechanical systems pose.

use std::fmt;

use nonholonomic::analysis::{self, AnalysisOptions, RankTest};
use serde::{Deserialize, Serialize};

use super::{ApiError, Model, Params, Result};
use crate::chaplygin::controllability::{
    self as ctrl, ControllabilityOptions, ControllabilityReport,
};
use crate::chaplygin::{ChaplyginRobot, ConservedQuantities};

/// Which actuators a Chaplygin analysis is about (Sec. 5's cases).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActuatorCase {
    /// The model's own actuators.
    #[default]
    Model,
    /// Two rotors (Sec. 5.2.1 sphere, Lemma 5.2 top).
    TwoRotors,
    /// One slider (Lemma A.1).
    OneSlider,
    /// Two sliders (Sec. 5.3, Case 2).
    TwoSliders,
}

/// What to analyse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalyzeRequest {
    /// The point (default: the model's default task start). Not for Chaplygin
    /// models, analysed at an equilibrium at rest (`gamma_e`).
    pub at: Option<Vec<f64>>,
    /// Highest bracket degree (1 ..= 6; Chaplygin: kinematic brackets, at most 4).
    pub depth: usize,
    /// Relative rank tolerance on singular values, in (0, 1).
    pub rank_tol: f64,
    /// Chaplygin: the actuators analysed.
    pub actuators: ActuatorCase,
    /// Chaplygin, one slider: its axis ν (default (1, 2, 2)).
    pub slider_axis: Option<[f64; 3]>,
    /// Chaplygin: the equilibrium Γe = Rᵀe₃ (default (0, 0, 1)).
    pub gamma_e: Option<[f64; 3]>,
}

impl Default for AnalyzeRequest {
    fn default() -> Self {
        Self {
            at: None,
            depth: 4,
            rank_tol: 1e-10,
            actuators: ActuatorCase::Model,
            slider_axis: None,
            gamma_e: None,
        }
    }
}

/// A bracket and its value at the point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BracketValue {
    /// The bracket, e.g. `[g1,g2]`.
    pub bracket: String,
    /// Its value.
    pub value: Vec<f64>,
}

/// The Lie-algebraic analysis at a point (`analyze --json` of a kinematic model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LieAnalysis {
    /// Model name.
    pub model: String,
    /// Parameter overrides.
    pub params: Params,
    /// The point.
    pub at: Vec<f64>,
    /// State names.
    pub state_names: Vec<String>,
    /// Dimension of the tangent space the ranks are compared with (the state
    /// dimension for Euclidean and angle coordinates; 3 per unit quaternion).
    pub tangent_dim: usize,
    /// Highest bracket degree.
    pub depth: usize,
    /// Rank tolerance.
    pub rank_tol: f64,
    /// Hall brackets of the input fields with their values.
    pub brackets: Vec<BracketValue>,
    /// Growth vector of the control distribution.
    pub growth_vector: Vec<usize>,
    /// Whether the input fields' brackets span the tangent space (LARC).
    pub bracket_generating: bool,
    /// Singular values behind `bracket_generating`.
    pub singular_values: Vec<f64>,
    /// The rank test behind `bracket_generating`.
    pub rank: RankTest,
    /// Whether brackets with the drift span the tangent space.
    pub accessible: bool,
    /// The rank test behind `accessible`.
    pub accessibility_rank: RankTest,
    /// q ∈ E = {det(f, g₁, g₂) = 0} (3 states, 2 inputs).
    #[serde(rename = "in_E")]
    pub in_e: Option<bool>,
    /// q ∈ S = {det(g₁, g₂, [g₁, g₂]) = 0}.
    #[serde(rename = "in_S")]
    pub in_s: Option<bool>,
    /// det(f, g₁, g₂).
    pub det_f_g1_g2: Option<f64>,
    /// det(g₁, g₂, [g₁, g₂]).
    pub det_g1_g2_g12: Option<f64>,
    /// The normal form of Theorem 1 that applies, if any.
    pub normal_form: Option<String>,
}

/// The configuration controllability of a Chaplygin model (Sec. 5), with the
/// generic Lie figures at rest as supporting data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MechanicalAnalysis {
    /// Model name.
    pub model: String,
    /// The actuators analysed (`Model`, `TwoRotors`, `OneSlider`, `TwoSliders`).
    pub actuators: String,
    /// The Sec. 5 report: symmetric products, fibre accessibility, verdict.
    #[serde(flatten)]
    pub report: ControllabilityReport,
    /// What the body conserves under internal torques (the spatial angular
    /// momentum R K for the sphere): why its full state is never accessible,
    /// and why the paper asks for configuration controllability from rest.
    pub conserved_quantities: ConservedQuantities,
    /// Supporting data: the generic Lie-rank tests in the tangent space of
    /// the full state, at rest at the identity attitude (only for Γe = e₃ and
    /// the model's actuators). From rest the drift vanishes, so these ranks
    /// need brackets of twice the depth to show the directions the motion
    /// reaches; at a moving state tangent_dim − rank = the number of
    /// conserved quantities (tests/chaplygin_geometry.rs).
    pub lie: Option<LieAnalysis>,
}

/// The outcome of [`Model::analyze`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
#[allow(clippy::large_enum_variant)]
pub enum AnalyzeOutcome {
    /// Lie-algebraic tests (kinematic models).
    Lie(LieAnalysis),
    /// Configuration controllability (Chaplygin models).
    Mechanical(MechanicalAnalysis),
}

impl Model {
    /// The analysis that fits the model (see the module docs).
    pub fn analyze(&self, req: &AnalyzeRequest) -> Result<AnalyzeOutcome> {
        if !(req.rank_tol > 0.0 && req.rank_tol < 1.0) {
            return Err(ApiError::field(
                "rank_tol",
                format!("{} must be in (0, 1)", req.rank_tol),
            ));
        }
        if let Some(robot) = self.robot() {
            return Ok(AnalyzeOutcome::Mechanical(
                self.analyze_mechanical(robot, req)?,
            ));
        }
        if req.actuators != ActuatorCase::Model
            || req.slider_axis.is_some()
            || req.gamma_e.is_some()
        {
            return Err(ApiError::Request(
                "`actuators`, `slider_axis` and `gamma_e` are options of the Chaplygin models (chaplygin-sphere, chaplygin-top, ...)"
                    .into(),
            ));
        }
        let q = match &req.at {
            Some(q) => q.clone(),
            None => {
                self.own_default_task()
                    .ok_or_else(|| {
                        ApiError::field(
                            "at",
                            format!("is needed: model '{}' has no default point", self.name),
                        )
                    })?
                    .start
            }
        };
        self.check_state("at", &q)?;
        Ok(AnalyzeOutcome::Lie(self.lie_analysis(
            &q,
            req.depth,
            req.rank_tol,
        )?))
    }

    fn lie_analysis(&self, q: &[f64], depth: usize, rank_tol: f64) -> Result<LieAnalysis> {
        if depth == 0 || depth > analysis::MAX_DEGREE {
            return Err(ApiError::field(
                "depth",
                format!("{depth} must be between 1 and {}", analysis::MAX_DEGREE),
            ));
        }
        let r = analysis::analyze(&self.system, q, &AnalysisOptions { depth, rank_tol })?;
        let s = r.singular_sets.as_ref();
        Ok(LieAnalysis {
            model: self.name.clone(),
            params: self.params.clone(),
            at: q.to_vec(),
            state_names: self.state_names(),
            tangent_dim: r.tangent_dim,
            depth,
            rank_tol,
            brackets: r
                .brackets
                .iter()
                .map(|(n, v)| BracketValue {
                    bracket: n.clone(),
                    value: v.clone(),
                })
                .collect(),
            growth_vector: r.growth_vector.clone(),
            bracket_generating: r.bracket_generating,
            singular_values: r.rank.singular_values.clone(),
            rank: r.rank.clone(),
            accessible: r.accessible,
            accessibility_rank: r.accessibility_rank.clone(),
            in_e: s.map(|s| s.in_e),
            in_s: s.map(|s| s.in_s),
            det_f_g1_g2: s.map(|s| s.det_e),
            det_g1_g2_g12: s.map(|s| s.det_s),
            normal_form: r.normal_form.map(|n| n.as_str().to_string()),
        })
    }

    fn analyze_mechanical(
        &self,
        robot: &ChaplyginRobot,
        req: &AnalyzeRequest,
    ) -> Result<MechanicalAnalysis> {
        if req.at.is_some() {
            return Err(ApiError::Request(
                "the Chaplygin analysis is at an equilibrium at rest: give `gamma_e`, not a point (`at`)"
                    .into(),
            ));
        }
        let sphere = robot.is_sphere();
        if req.actuators != ActuatorCase::Model && !self.params.0.is_empty() {
            return Err(ApiError::Request(format!(
                "parameters apply to the model's own actuators; the paper's {:?} case has its own parameters (see `nonholonomic_models::chaplygin::controllability`)",
                req.actuators
            )));
        }
        if req.slider_axis.is_some() && req.actuators != ActuatorCase::OneSlider {
            return Err(ApiError::field("slider_axis", "needs actuators one-slider"));
        }
        let params = match req.actuators {
            ActuatorCase::Model => robot.params().clone(),
            ActuatorCase::TwoRotors if sphere => ctrl::two_rotor_sphere(),
            ActuatorCase::TwoRotors => ctrl::two_rotor_top(),
            ActuatorCase::OneSlider => {
                ctrl::one_slider_top(req.slider_axis.unwrap_or([1.0, 2.0, 2.0]))
            }
            ActuatorCase::TwoSliders => ctrl::two_slider_top(),
        };
        let analysed = ChaplyginRobot::new(params)?;
        let gamma_e = req.gamma_e.unwrap_or([0.0, 0.0, 1.0]);
        let opts = ControllabilityOptions {
            rank_tol: req.rank_tol,
            bracket_degree: req.depth.clamp(1, 4),
            ..ControllabilityOptions::default()
        };
        let report = ctrl::analyze(&analysed, gamma_e, &opts)?;
        let lie = if req.actuators == ActuatorCase::Model && req.gamma_e.is_none() {
            let rest = robot.rest_state(&[0.0; 3], &[0.0; 2]);
            Some(self.lie_analysis(&rest, req.depth.clamp(1, 3), req.rank_tol)?)
        } else {
            None
        };
        Ok(MechanicalAnalysis {
            model: self.name.clone(),
            actuators: format!("{:?}", req.actuators),
            conserved_quantities: analysed.conserved_quantities(),
            report,
            lie,
        })
    }
}

impl fmt::Display for AnalyzeOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Lie(r) => r.fmt(f),
            Self::Mechanical(m) => m.fmt(f),
        }
    }
}

impl fmt::Display for LieAnalysis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let params = self.params.describe();
        writeln!(
            f,
            "nonholonomic analyze: {}{} at ({}) = {}",
            self.model,
            if params.is_empty() {
                String::new()
            } else {
                format!(" ({params})")
            },
            self.state_names.join(", "),
            super::plan::fmt_vec(&self.at)
        )?;
        writeln!(f, "  brackets (convention [X, Y] = DY·X − DX·Y):")?;
        for b in &self.brackets {
            let vals: Vec<String> = b.value.iter().map(|x| format!("{x:.6e}")).collect();
            writeln!(f, "    {:<24} = ({})", b.bracket, vals.join(", "))?;
        }
        let sv: Vec<String> = self
            .singular_values
            .iter()
            .map(|x| format!("{x:.3e}"))
            .collect();
        writeln!(
            f,
            "  growth vector {:?}; bracket generating: {} (singular values [{}], threshold {:.1e})",
            self.growth_vector,
            if self.bracket_generating { "yes" } else { "no" },
            sv.join(", "),
            self.rank.threshold
        )?;
        write!(
            f,
            "  accessible (brackets with the drift): {}",
            if self.accessible { "yes" } else { "no" }
        )?;
        if let (Some(in_e), Some(in_s), Some(de), Some(ds)) =
            (self.in_e, self.in_s, self.det_f_g1_g2, self.det_g1_g2_g12)
        {
            write!(
                f,
                "\n  det(f, g1, g2) = {de:.6e} ({} E); det(g1, g2, [g1, g2]) = {ds:.6e} ({} S)",
                if in_e { "in" } else { "not in" },
                if in_s { "in" } else { "not in" }
            )?;
            match &self.normal_form {
                Some(n) => write!(f, "\n  normal form ({n}) of Theorem 1 applies")?,
                None => write!(f, "\n  no normal form of Theorem 1 applies here")?,
            }
        }
        Ok(())
    }
}

impl fmt::Display for MechanicalAnalysis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let rep = &self.report;
        writeln!(
            f,
            "{}: controllability of the {} at Γe = ({:.4}, {:.4}, {:.4})",
            self.model, rep.case, rep.gamma_e[0], rep.gamma_e[1], rep.gamma_e[2]
        )?;
        writeln!(f, "  verdict: {:?} ({})", rep.verdict, rep.source)?;
        writeln!(f, "  reason:  {}", rep.reason)?;
        write!(
            f,
            "  A(Γe) singular values: {}",
            rep.connection
                .singular_values
                .iter()
                .map(|s| format!("{s:.4e}"))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
        write!(
            f,
            "\n  fibre accessibility (kinematic brackets to degree {}): rank {} of 5",
            rep.fibre_accessibility.degree, rep.fibre_accessibility.rank.rank
        )?;
        if let Some(d) = &rep.fibre_determinant {
            write!(
                f,
                "\n  Appendix 8.2 determinant: {:.6e} (closed form {:?}), Δ12 = {:.4e}",
                d.numeric, d.closed_form, d.delta12
            )?;
        }
        if let Some(t) = &rep.two_actuators {
            write!(
                f,
                "\n  Lemma 5.2: Γe·(A1×A2) = {:.6e}, JΓe·(M12(1)×M12(2))/det M11 residual {:.1e}",
                t.gamma_dot_a1_a2, t.identity_residual
            )?;
        }
        if let Some(s) = &rep.single_input {
            write!(
                f,
                "\n  Lemma A.1: <Y:Y> in the Krylov span: {} (relative residual {:.3e}; scalar {:?})",
                s.holds, s.span.relative, s.seed_scalar
            )?;
        }
        if let Some(s) = &rep.sliders {
            write!(
                f,
                "\n  Sec. 5.3 Case 2 condition holds: {} (identity residuals {:?})",
                s.holds, s.identity_residuals
            )?;
        }
        let c = &self.conserved_quantities;
        if c.count() > 0 {
            write!(
                f,
                "\n  conserved under internal torques: {} ({} scalars: the full state is never accessible; the question is configuration controllability from rest)",
                c.names.join(", "),
                c.count()
            )?;
        } else {
            write!(
                f,
                "\n  conserved under internal torques: nothing ({})",
                c.description
            )?;
        }
        if let Some(l) = &self.lie {
            write!(
                f,
                "\n  supporting data (full state at rest, tangent space of dimension {}, brackets to degree {}): accessibility rank {}, growth vector {:?} (from rest the drift vanishes, so deeper brackets are needed to see every reachable direction)",
                l.tangent_dim, l.depth, l.accessibility_rank.rank, l.growth_vector
            )?;
        }
        Ok(())
    }
}
