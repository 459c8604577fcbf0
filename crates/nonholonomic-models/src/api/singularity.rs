//! Configuration singularities: the Gramian (7) of seed 001 along a control,
//! its rank, the adjoint p(T) and the singular-extremal checks of eqs.
//! (15)/(16); and the σ-map: λ_min/λ_max of the Gramian over a grid of one
//! state coordinate and one parameter, computed in parallel (rayon).

use std::fmt;

use nonholonomic::analysis::{ExtremalCheck, SingularityOptions, configuration_singularity};
use nonholonomic::param::{BasisSpec, Control, Parametrization};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{ApiError, Model, Params, Result};
use crate::SingularFamily;
use crate::registry;

/// A family of controls to test.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlFamily {
    /// The zero control.
    #[default]
    Zero,
    /// A generic loop: input 2k follows √2 sin(2πt/T), input 2k+1 √2 cos(2πt/T).
    Loop,
    /// Corollary 2, case 1 (SRC form (27)).
    #[serde(rename = "corollary2-case1")]
    Corollary2Case1,
    /// Corollary 2, case 2 (SRC form (27)).
    #[serde(rename = "corollary2-case2")]
    Corollary2Case2,
}

impl ControlFamily {
    /// The family by its name (`zero`, `loop`, `corollary2-case1`, `corollary2-case2`).
    pub fn parse(name: &str) -> Result<Self> {
        Ok(match name {
            "zero" => Self::Zero,
            "loop" => Self::Loop,
            "corollary2-case1" => Self::Corollary2Case1,
            "corollary2-case2" => Self::Corollary2Case2,
            other => {
                return Err(ApiError::field(
                    "family",
                    format!(
                        "'{other}': unknown control family '{other}'; use zero, loop, corollary2-case1 or corollary2-case2"
                    ),
                ));
            }
        })
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Zero => "zero",
            Self::Loop => "loop",
            Self::Corollary2Case1 => "corollary2-case1",
            Self::Corollary2Case2 => "corollary2-case2",
        }
    }
}

/// Which control to test for a configuration singularity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SingularityRequest {
    /// Start state (default: the model's default task start).
    pub start: Option<Vec<f64>>,
    /// Horizon T (s).
    pub horizon: f64,
    /// Basis (default Fourier, 2 harmonics).
    pub basis: Option<BasisSpec>,
    /// A given control (its basis and horizon must match), instead of `family`.
    pub control: Option<Control>,
    /// The control family (default zero).
    pub family: Option<ControlFamily>,
    /// Singular when λ_min/λ_max of the Gramian is below this, in (0, 1).
    pub rank_tol: f64,
}

impl Default for SingularityRequest {
    fn default() -> Self {
        Self {
            start: None,
            horizon: 1.0,
            basis: None,
            control: None,
            family: None,
            rank_tol: 1e-10,
        }
    }
}

/// The Gramian along one control (`singularity --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SingularityOutcome {
    /// Model name.
    pub model: String,
    /// Parameter overrides.
    pub params: Params,
    /// Start state.
    pub start: Vec<f64>,
    /// Horizon (s).
    pub horizon: f64,
    /// The control's family (`file` for a given control).
    pub family: String,
    /// Singular values of the Gramian (7), decreasing.
    pub gramian_singular_values: Vec<f64>,
    /// λ_min/λ_max.
    pub ratio: f64,
    /// The tolerance.
    pub rank_tol: f64,
    /// Whether the control is singular.
    pub singular: bool,
    /// The adjoint p(T) (null vector of the Gramian), when singular.
    pub adjoint_final: Option<Vec<f64>>,
    /// p(0) = Φ(T, 0)ᵀp(T).
    pub adjoint_initial: Option<Vec<f64>>,
    /// The checks of the singular extremal (pᵀG = 0, H constant).
    pub extremal: Option<ExtremalCheck>,
}

/// A σ-map over (coordinate, parameter).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridRequest {
    /// The control and the base point (its `start` gives the other coordinates).
    pub control: SingularityRequest,
    /// Index of the state coordinate swept.
    pub coordinate: usize,
    /// (from, to, n) of the coordinate.
    pub coordinate_range: (f64, f64, usize),
    /// The parameter swept.
    pub param: String,
    /// (from, to, n) of the parameter.
    pub param_range: (f64, f64, usize),
}

impl Default for GridRequest {
    fn default() -> Self {
        Self {
            control: SingularityRequest::default(),
            coordinate: 1,
            coordinate_range: (0.0, std::f64::consts::TAU, 100),
            param: "p3".into(),
            param_range: (-0.5, 0.5, 100),
        }
    }
}

/// One grid point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridCell {
    /// Value of the coordinate.
    pub coordinate: f64,
    /// Value of the parameter.
    pub param: f64,
    /// σ_min of the Gramian.
    pub sigma_min: f64,
    /// λ_min/λ_max.
    pub ratio: f64,
}

/// The σ-map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridOutcome {
    /// Model name.
    pub model: String,
    /// The swept coordinate's name.
    pub coordinate_name: String,
    /// The swept parameter.
    pub param: String,
    /// Axis label of the coordinate, with its unit where known ("theta2 (rad)").
    pub coordinate_label: String,
    /// Axis label of the parameter, with its unit ("p3 (kg m²/s)").
    pub param_label: String,
    /// The control's family.
    pub family: String,
    /// Grid size (coordinate points, parameter points).
    pub shape: (usize, usize),
    /// Cells, parameter-major.
    pub cells: Vec<GridCell>,
    /// Number of points.
    pub grid_points: usize,
    /// Points with λ_min/λ_max below the tolerance.
    pub singular_points: usize,
    /// Values of the coordinate where the model's singular set S lies (the
    /// SRC manipulator's sin θ2 = 0, when θ2 is swept), to draw over the map.
    pub singular_set_at: Vec<f64>,
    /// What `singular_set_at` marks.
    pub singular_set: Option<String>,
}

/// The unit in a parameter description ("mass of the base [kg]" → "kg").
fn unit_of(description: &str) -> Option<String> {
    let start = description.find('[')? + 1;
    let end = start + description[start..].find(']')?;
    Some(description[start..end].replace("^2", "²"))
}

fn points((from, to, n): (f64, f64, usize)) -> Vec<f64> {
    if n == 1 {
        return vec![from];
    }
    (0..n)
        .map(|i| from + (to - from) * i as f64 / (n - 1) as f64)
        .collect()
}

impl Model {
    fn singularity_inputs(&self, req: &SingularityRequest) -> Result<(Vec<f64>, Parametrization)> {
        let start = match &req.start {
            Some(s) => s.clone(),
            None => self.default_start("start")?,
        };
        self.check_state("start", &start)?;
        if !(req.horizon.is_finite() && req.horizon > 0.0) {
            return Err(ApiError::field(
                "horizon",
                format!("{} must be a finite number > 0 (seconds)", req.horizon),
            ));
        }
        if !(req.rank_tol > 0.0 && req.rank_tol < 1.0) {
            return Err(ApiError::field(
                "rank_tol",
                format!("{} must be in (0, 1)", req.rank_tol),
            ));
        }
        let spec = req.basis.unwrap_or(BasisSpec::Fourier { harmonics: 2 });
        let param = Parametrization::new(spec.build(req.horizon)?, self.nu());
        Ok((start, param))
    }

    /// The coefficients of the requested control on `param`.
    fn singularity_control(
        &self,
        req: &SingularityRequest,
        param: &Parametrization,
    ) -> Result<Vec<f64>> {
        if let Some(c) = &req.control {
            if req.family.is_some() {
                return Err(ApiError::Request(
                    "give a `control` or a `family`, not both".into(),
                ));
            }
            let spec = req.basis.unwrap_or(BasisSpec::Fourier { harmonics: 2 });
            if c.spec != spec || (c.horizon - req.horizon).abs() > 1e-12 * req.horizon {
                return Err(ApiError::field(
                    "control",
                    format!(
                        "is a {} control on [0, {}]; pass the matching basis/harmonics/horizon",
                        c.spec.name(),
                        c.horizon
                    ),
                ));
            }
            c.validate(self.nu())?;
            return Ok(c.lambda());
        }
        let family = req.family.unwrap_or_default();
        let f = match family {
            ControlFamily::Zero => return Ok(vec![0.0; param.n_params()]),
            ControlFamily::Loop => {
                let t_end = param.horizon();
                return Ok(param.project(|t, u| {
                    let w = 2.0 * std::f64::consts::PI * t / t_end;
                    for (j, uj) in u.iter_mut().enumerate() {
                        *uj = std::f64::consts::SQRT_2 * if j % 2 == 0 { w.sin() } else { w.cos() };
                    }
                }));
            }
            ControlFamily::Corollary2Case1 => SingularFamily::Case1,
            ControlFamily::Corollary2Case2 => SingularFamily::Case2,
        };
        let name = family.name();
        match &self.system {
            registry::Model::Src(m) => m.singular_control(f, param).ok_or_else(|| {
                ApiError::field(
                    "family",
                    format!("'{name}' is defined for form (27), model src-manipulator"),
                )
            }),
            _ => Err(ApiError::field(
                "family",
                format!("'{name}' is defined for model src-manipulator only"),
            )),
        }
    }

    fn family_label(req: &SingularityRequest) -> String {
        match (req.family, &req.control) {
            (Some(f), _) => f.name().to_string(),
            (None, Some(_)) => "file".to_string(),
            (None, None) => "zero".to_string(),
        }
    }

    /// Whether the control of `req` is a configuration singularity (Gramian
    /// rank), with the adjoint and the singular-extremal checks when it is.
    pub fn singularity(&self, req: &SingularityRequest) -> Result<SingularityOutcome> {
        let (start, param) = self.singularity_inputs(req)?;
        let lambda = self.singularity_control(req, &param)?;
        let opts = SingularityOptions {
            rank_tol: req.rank_tol,
            ..SingularityOptions::default()
        };
        let r = configuration_singularity(&self.system, &param, &lambda, &start, &opts)?;
        Ok(SingularityOutcome {
            model: self.name.clone(),
            params: self.params.clone(),
            start,
            horizon: req.horizon,
            family: Self::family_label(req),
            gramian_singular_values: r.gramian_singular_values,
            ratio: r.ratio,
            rank_tol: req.rank_tol,
            singular: r.singular,
            adjoint_final: r.adjoint_final,
            adjoint_initial: r.adjoint_initial,
            extremal: r.extremal,
        })
    }

    /// The σ-map of `req`, in parallel; `progress` is called once per grid
    /// point done (from worker threads).
    pub fn singularity_grid(
        &self,
        req: &GridRequest,
        progress: &(dyn Fn() + Sync),
    ) -> Result<GridOutcome> {
        let (start, param) = self.singularity_inputs(&req.control)?;
        for (field, r) in [
            ("coordinate_range", req.coordinate_range),
            ("param_range", req.param_range),
        ] {
            if !(r.0.is_finite() && r.1.is_finite()) || r.2 == 0 {
                return Err(ApiError::field(
                    field,
                    format!(
                        "({}, {}, {}) must be finite bounds and N ≥ 1",
                        r.0, r.1, r.2
                    ),
                ));
            }
            if let Some(x) = [r.0, r.1].into_iter().find(|x| x.abs() > 1e100) {
                return Err(ApiError::field(
                    field,
                    format!(
                        "has the bound {x:e}, too large for a state or a parameter (|v| ≤ 1e100)"
                    ),
                ));
            }
        }
        let n_points = req.coordinate_range.2.saturating_mul(req.param_range.2);
        if n_points > super::MAX_GRID_POINTS {
            return Err(ApiError::field(
                "param_range",
                format!(
                    "with the coordinate range the grid has {n_points} points, more than the {} supported",
                    super::MAX_GRID_POINTS
                ),
            ));
        }
        if req.coordinate >= start.len() {
            return Err(ApiError::field(
                "coordinate",
                format!(
                    "{} must be below the state dimension {}",
                    req.coordinate,
                    start.len()
                ),
            ));
        }
        let with_param = |v: f64| {
            let mut p = self.params.0.clone();
            p.retain(|(k, _)| *k != req.param);
            p.push((req.param.clone(), v));
            Model::new(&self.name, &p)
        };
        // Validate the parameter and the control once.
        with_param(req.param_range.0)?.singularity_control(&req.control, &param)?;
        let cells: Vec<(f64, f64)> = points(req.param_range)
            .into_iter()
            .flat_map(|pv| {
                points(req.coordinate_range)
                    .into_iter()
                    .map(move |cv| (pv, cv))
            })
            .collect();
        let quick = SingularityOptions {
            rank_tol: req.control.rank_tol,
            samples: 2,
            ..SingularityOptions::default()
        };
        let results: Vec<Result<GridCell>> = cells
            .par_iter()
            .map(|&(pv, cv)| {
                let model = with_param(pv)?;
                let mut q = start.clone();
                q[req.coordinate] = cv;
                let lambda = model.singularity_control(&req.control, &param)?;
                let r = configuration_singularity(&model.system, &param, &lambda, &q, &quick)?;
                progress();
                Ok(GridCell {
                    coordinate: cv,
                    param: pv,
                    sigma_min: r.gramian_singular_values.last().copied().unwrap_or(0.0),
                    ratio: r.ratio,
                })
            })
            .collect();
        let cells = results.into_iter().collect::<Result<Vec<_>>>()?;
        let singular_points = cells
            .iter()
            .filter(|c| c.ratio < req.control.rank_tol)
            .count();
        let src = matches!(&self.system, registry::Model::Src(_)) && req.coordinate == 1;
        let (lo, hi) = (
            req.coordinate_range.0.min(req.coordinate_range.1),
            req.coordinate_range.0.max(req.coordinate_range.1),
        );
        let singular_set_at = if src {
            let pi = std::f64::consts::PI;
            ((lo / pi).ceil() as i64..=(hi / pi).floor() as i64)
                .map(|k| k as f64 * pi)
                .collect()
        } else {
            Vec::new()
        };
        let coordinate_name = self.state_names()[req.coordinate].clone();
        let coordinate_label =
            if nonholonomic::system::ControlAffine::is_angle(&self.system, req.coordinate) {
                format!("{coordinate_name} [rad]")
            } else {
                coordinate_name.clone()
            };
        let param_label = registry::models()
            .iter()
            .find(|m| m.name == self.name)
            .and_then(|m| m.params.iter().find(|p| p.name == req.param))
            .and_then(|p| unit_of(p.description))
            .map_or(req.param.clone(), |u| format!("{} [{u}]", req.param));
        Ok(GridOutcome {
            model: self.name.clone(),
            coordinate_name,
            coordinate_label,
            param_label,
            singular_set: src.then(|| "the singular set S = {sin θ2 = 0}".to_string()),
            param: req.param.clone(),
            family: Self::family_label(&req.control),
            shape: (req.coordinate_range.2, req.param_range.2),
            grid_points: cells.len(),
            singular_points,
            cells,
            singular_set_at,
        })
    }
}

impl fmt::Display for SingularityOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sv: Vec<String> = self
            .gramian_singular_values
            .iter()
            .map(|x| format!("{x:.4e}"))
            .collect();
        writeln!(
            f,
            "nonholonomic singularity: {} from {:?}, T = {}",
            self.model, self.start, self.horizon
        )?;
        writeln!(
            f,
            "  Gramian (7) singular values: [{}]; λ_min/λ_max = {:.3e}",
            sv.join(", "),
            self.ratio
        )?;
        write!(
            f,
            "  {} (tolerance {:.0e})",
            if self.singular {
                "singular control (configuration singularity)"
            } else {
                "regular control"
            },
            self.rank_tol
        )?;
        if let (Some(p), Some(x)) = (&self.adjoint_final, &self.extremal) {
            write!(f, "\n  adjoint p(T) = {p:?}")?;
            write!(
                f,
                "\n  singular extremal: max |pᵀG| = {:.1e}, H = pᵀf varies by {:.1e}",
                x.max_p_g, x.hamiltonian_variation
            )?;
        }
        Ok(())
    }
}
