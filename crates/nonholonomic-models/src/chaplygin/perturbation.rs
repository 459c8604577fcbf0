//! The perturbative motion planner of Sec. 6.1–6.2 (seed 000), as decoded in
//! the design note `chaplygin.md` §5: two stages of sinusoidal shape
//! accelerations v(t) for three rotors, from rest at attitude Re and x = 0.
//!
//! Notation: w = ∫v, s = ∫w, I_ij = ∫ s_i w_j. At the end of a stage with
//! s = w = 0 the attitude and position are, to second order,
//! z = DAe I and x = −a e₃ × Re (DAe + Pe) I with I = (I₁₂, I₁₃, I₂₃),
//! DAe = [DA₁₂ DA₁₃ DA₂₃], Pe = [A₁×A₂ A₁×A₃ A₂×A₃] at Γe, and
//! DA_ij = A_i × A_j + ∂A_j/∂Γ (Γ × A_i) − ∂A_i/∂Γ (Γ × A_j) (§5.2).
//!
//! 1. x̃ with xf = −a e₃ × Re x̃ (its vertical component is free), d = x̃ − zf,
//!    I* = Pe⁻¹ d.
//! 2. Stage 1 on [0, T₁], T₁ = 2π/ω_v: the family of the sphere (6.1.2) or the
//!    top (6.2), with amplitudes of minimum Σa² giving I(T₁) = I*:
//!    ν = (ω_v²/π) I*, a₁ = ((ν₁²+ν₂²)ν₁²/(ν₁²+ν₃²))^¼, a₂ = −ν₁/a₁,
//!    a₃₂ = −ν₂/a₁, a₃₁ = ν₃/a₂ (rotors relabelled when ν₁ = 0).
//! 3. Stage 2 on [T₁, T₁ + 2π/ω̃]: v = b ω̃ sin(ω̃(t − T₁)) with
//!    b = −(ω̃/2π) A⁻¹(Γ₁)[zf − DAe I*], Γ₁ = (Re expm(DAe I*)^)ᵀ e₃ (the minus
//!    sign the seed lost).
//!
//! The torque applied is u = Δ(Γ(t)) ũ with the control transformation
//! ũ = v + ½ Σ DΔ_ij(Γe) w_i w_j − m_T g Σ Mt₂₁(Γe) h_i s_i,
//! h_i = Γe × (ρ_c × A_ie) (§5.3: the signs and factors that reproduce the
//! paper's numbers and cancel the O(ε²) error of ṙ).

use num_dual::Dual64;
use serde::Serialize;

use super::rotation::{quat_exp, quat_mul, quat_to_matrix};
use super::{Actuators, ChaplyginParams, ChaplyginRobot, SHAPE};
use nonholonomic::sim::{IntegratorOptions, Trajectory, simulate_law_at, uniform_times};
use nonholonomic::system::ControlAffine;

/// The stage-1 control family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    /// Sec. 6.1.2: v₁ = a₁ω_v[sin θ − k₁ sin k₁θ], v₂ = a₂ω_v[cos θ − k₂ cos k₂θ],
    /// v₃ = a₃₁ω_v[sin θ − k₃₁ sin k₃₁θ] + a₃₂ω_v[cos θ − k₃₂ cos k₃₂θ]
    /// (w, s vanish at T₁).
    Sphere,
    /// Sec. 6.2 (the garbled 23, 33, 43, 52 read as 2³, 3³, 4³, 5²): also
    /// v⁽³⁾, v⁽⁴⁾ vanish at T₁, as the top's gravity term needs.
    Top,
}

/// Parameters of the perturbative planner (every one of the paper's).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerturbationOptions {
    /// Final exponential coordinates zf (relative to the start attitude).
    pub zf: [f64; 3],
    /// Final contact position xf.
    pub xf: [f64; 2],
    /// Vertical component of Re x̃ (x̃₃ for Re = I); `None`: the value that
    /// minimises a₁² + a₂² + a₃₁² + a₃₂².
    pub x_tilde_3: Option<f64>,
    /// The integers (k₁, k₂, k₃₁, k₃₂) of the sphere family.
    pub k: [u32; 4],
    /// Stage-1 frequency ω_v (T₁ = 2π/ω_v).
    pub omega_v: f64,
    /// Stage-2 frequency ω̃ (stage 2 lasts 2π/ω̃).
    pub omega_tilde: f64,
    /// Stage-1 family; `None`: the sphere's for ρ_c = 0, the top's otherwise.
    pub family: Option<Family>,
    /// Start attitude Re (unit quaternion w, x, y, z).
    pub start: [f64; 4],
}

impl Default for PerturbationOptions {
    fn default() -> Self {
        Self {
            zf: [0.0; 3],
            xf: [0.0; 2],
            x_tilde_3: None,
            k: [4, 3, 2, 2],
            omega_v: 1.0,
            omega_tilde: 1.0,
            family: None,
            start: [1.0, 0.0, 0.0, 0.0],
        }
    }
}

/// Why the planner cannot produce a plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerturbationError {
    /// The model is not one the planner covers.
    #[error("the perturbative planner {0}")]
    Unsupported(String),
    /// An option is out of range.
    #[error("invalid perturbative-planner option {what}: {reason}")]
    Invalid {
        /// The option.
        what: String,
        /// Why and how to fix it.
        reason: String,
    },
    /// A matrix the planner inverts is singular.
    #[error(
        "the perturbative planner needs {what} to be invertible, but it is singular (det = {det:.3e}); {hint}"
    )]
    Singular {
        /// Which matrix.
        what: String,
        /// Its determinant.
        det: f64,
        /// What to do.
        hint: String,
    },
    /// The simulation failed.
    #[error(transparent)]
    Simulation(#[from] nonholonomic::Error),
}

/// One sinusoidal term c ω sin(kω(t − t₀)) or c ω cos(kω(t − t₀)) of an
/// acceleration v on [t₀, t₀ + 2π/ω], with its integrals w, s, v⁽³⁾, v⁽⁴⁾
/// from t₀ in closed form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
struct Term {
    c: f64,
    k: f64,
    omega: f64,
    cosine: bool,
}

impl Term {
    /// (v, w, s, v⁽³⁾, v⁽⁴⁾) at τ = t − t₀.
    fn eval(&self, tau: f64) -> [f64; 5] {
        let (c, k, om) = (self.c, self.k, self.omega);
        let ph = k * om * tau;
        let (sn, cs) = ph.sin_cos();
        let kw = k * om;
        if self.cosine {
            [
                c * om * cs,
                c * sn / k,
                c * (1.0 - cs) / (k * kw),
                c * (tau - sn / kw) / (k * kw),
                c * (0.5 * tau * tau - (1.0 - cs) / (kw * kw)) / (k * kw),
            ]
        } else {
            [
                c * om * sn,
                c * (1.0 - cs) / k,
                c * (tau - sn / kw) / k,
                c * (0.5 * tau * tau - (1.0 - cs) / (kw * kw)) / k,
                c * (tau * tau * tau / 6.0 - (tau - sn / kw) / (kw * kw)) / k,
            ]
        }
    }
}

/// A planned maneuver: the paper's parameters and the data of the control
/// transformation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerturbativePlan {
    /// Stage-1 amplitudes (a₁, a₂, a₃₁, a₃₂) (in the relabelled rotors).
    pub a: [f64; 4],
    /// Stage-2 amplitudes (b₁, b₂, b₃) (in the relabelled rotors).
    pub b: [f64; 3],
    /// x̃ (with xf = −a e₃ × Re x̃).
    pub x_tilde: [f64; 3],
    /// The integers (k₁, k₂, k₃₁, k₃₂) (sphere family; unused by the top's).
    pub k: [u32; 4],
    /// ω_v.
    pub omega_v: f64,
    /// ω̃.
    pub omega_tilde: f64,
    /// The end of stage 1, T₁ (0 when stage 1 is skipped, d = 0).
    pub t1: f64,
    /// The horizon T = T₁ + 2π/ω̃.
    #[serde(rename = "T")]
    pub horizon: f64,
    /// The stage-1 family.
    pub family: Family,
    /// I* = Pe⁻¹(x̃ − zf).
    pub i_star: [f64; 3],
    /// Rotor relabelling: planner rotor k is the model's rotor `relabel[k]`.
    pub relabel: [usize; 3],
    /// Predicted attitude after stage 1, z₁ = DAe I*.
    pub z1_predicted: [f64; 3],
    stage1: [Vec<Term>; 3],
    stage2: [Vec<Term>; 3],
    /// ½ DΔ_ij(Γe) (planner labels), [i][j] → 3-vector.
    half_ddelta: [[[f64; 3]; 3]; 3],
    /// m_T g Mt₂₁(Γe) h_i (planner labels), [i] → 3-vector.
    gravity_gain: [[f64; 3]; 3],
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Solve M x = b for a 3×3 matrix given by its columns (Cramer's rule).
fn solve_cols(cols: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let m = [
        [cols[0][0], cols[1][0], cols[2][0]],
        [cols[0][1], cols[1][1], cols[2][1]],
        [cols[0][2], cols[1][2], cols[2][2]],
    ];
    let d = det3(&m);
    let scale: f64 = m.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
    if d.is_nan() || d.abs() <= 1e-13 * scale.powi(3) {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut mk = m;
        for r in 0..3 {
            mk[r][k] = b[r];
        }
        *xk = det3(&mk) / d;
    }
    Some(x)
}

/// The connection data at Γ for the planner: A columns, Δ (3×3), and their
/// derivatives along δΓ by forward AD.
struct Connection {
    a: [[f64; 3]; 3],
    delta: [[f64; 3]; 3],
}

fn connection_at(robot: &ChaplyginRobot, gamma: &[f64; 3]) -> Connection {
    let (a, d) = robot.connection(gamma, &[0.0; 3]);
    Connection {
        a: [a[0], a[1], a[2]],
        delta: [[d[0], d[1], d[2]], [d[3], d[4], d[5]], [d[6], d[7], d[8]]],
    }
}

/// (∂A_i/∂Γ[δ] columns, ∂Δ/∂Γ[δ]) at Γ.
fn connection_derivative(
    robot: &ChaplyginRobot,
    gamma: &[f64; 3],
    dir: &[f64; 3],
) -> ([[f64; 3]; 3], [[f64; 3]; 3]) {
    let g: [Dual64; 3] = std::array::from_fn(|k| Dual64::new(gamma[k], dir[k]));
    let zero = [Dual64::from(0.0); 3];
    let (a, d) = robot.connection(&g, &zero);
    let da = std::array::from_fn(|i| std::array::from_fn(|r| a[i][r].eps));
    let dd = std::array::from_fn(|i| std::array::from_fn(|k| d[i * 3 + k].eps));
    (da, dd)
}

/// Permute the rotors of a three-rotor robot: new rotor k = old `perm[k]`.
fn relabelled(robot: &ChaplyginRobot, perm: [usize; 3]) -> ChaplyginRobot {
    let mut p: ChaplyginParams = robot.params().clone();
    if let Actuators::Rotors { columns, inertias } = &mut p.actuators {
        let (c0, i0) = (columns.clone(), inertias.clone());
        for k in 0..3 {
            columns[k] = c0[perm[k]];
            inertias[k] = i0[perm[k]];
        }
    }
    ChaplyginRobot::new(p).expect("a relabelling of a valid robot is valid")
}

const PERMS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [1, 0, 2],
    [0, 2, 1],
    [2, 0, 1],
    [1, 2, 0],
    [2, 1, 0],
];

/// Geometry of the maneuver at Γe (planner labels).
struct Geometry {
    conn: Connection,
    dae: [[f64; 3]; 3],
    pe: [[f64; 3]; 3],
    gamma_e: [f64; 3],
}

fn geometry(robot: &ChaplyginRobot, gamma_e: &[f64; 3]) -> Geometry {
    let conn = connection_at(robot, gamma_e);
    let a = conn.a;
    // ∂A_j/∂Γ (Γ × A_i) for all i, j.
    let mut da_along = [[[0.0; 3]; 3]; 3]; // [i][j] = ∂A_j/∂Γ[Γ × A_i]
    for i in 0..3 {
        let (da, _) = connection_derivative(robot, gamma_e, &cross(gamma_e, &a[i]));
        da_along[i] = da;
    }
    let pairs = [(0, 1), (0, 2), (1, 2)];
    let mut dae = [[0.0; 3]; 3];
    let mut pe = [[0.0; 3]; 3];
    for (c, &(i, j)) in pairs.iter().enumerate() {
        let axa = cross(&a[i], &a[j]);
        for r in 0..3 {
            dae[c][r] = axa[r] + da_along[i][j][r] - da_along[j][i][r];
        }
        pe[c] = axa;
    }
    Geometry {
        conn,
        dae,
        pe,
        gamma_e: *gamma_e,
    }
}

/// Minimum-Σa² amplitudes for ν (needs ν₁ ≠ 0).
fn amplitudes(nu: &[f64; 3]) -> [f64; 4] {
    let (n1, n2, n3) = (nu[0], nu[1], nu[2]);
    let a1 = ((n1 * n1 + n2 * n2) * n1 * n1 / (n1 * n1 + n3 * n3)).powf(0.25);
    let a2 = -n1 / a1;
    [a1, a2, n3 / a2, -n2 / a1]
}

fn amplitude_cost(nu: &[f64; 3]) -> f64 {
    let n = nu.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n == 0.0 {
        return 0.0;
    }
    if nu[0].abs() <= 1e-12 * n {
        return f64::INFINITY;
    }
    amplitudes(nu).iter().map(|v| v * v).sum()
}

fn stage1_terms(family: Family, a: &[f64; 4], k: &[u32; 4], om: f64) -> [Vec<Term>; 3] {
    let t = |c: f64, k: f64, cosine: bool| Term {
        c,
        k,
        omega: om,
        cosine,
    };
    match family {
        Family::Sphere => {
            let kf = k.map(f64::from);
            [
                vec![t(a[0], 1.0, false), t(-a[0] * kf[0], kf[0], false)],
                vec![t(a[1], 1.0, true), t(-a[1] * kf[1], kf[1], true)],
                vec![
                    t(a[2], 1.0, false),
                    t(-a[2] * kf[2], kf[2], false),
                    t(a[3], 1.0, true),
                    t(-a[3] * kf[3], kf[3], true),
                ],
            ]
        }
        Family::Top => [
            vec![
                t(a[0], 1.0, false),
                t(-8.0 * a[0], 2.0, false),
                t(-3.0 / 7.0 * 27.0 * a[0], 3.0, false),
                t(3.0 / 7.0 * 64.0 * a[0], 4.0, false),
            ],
            vec![t(a[1], 1.0, true), t(-25.0 * a[1], 5.0, true)],
            vec![
                t(a[2], 1.0, false),
                t(-27.0 * a[2], 3.0, false),
                t(-2.0 / 3.0 * 8.0 * a[2], 2.0, false),
                t(2.0 / 3.0 * 64.0 * a[2], 4.0, false),
                t(a[3], 1.0, true),
                t(-25.0 * a[3], 5.0, true),
            ],
        ],
    }
}

fn validate(robot: &ChaplyginRobot, o: &PerturbationOptions) -> Result<(), PerturbationError> {
    if !robot.has_rotors() || robot.actuators() != 3 {
        return Err(PerturbationError::Unsupported(
            "covers three rotors only (Sec. 6); use --method jacobian for other actuators".into(),
        ));
    }
    let inv = |what: &str, reason: String| PerturbationError::Invalid {
        what: what.into(),
        reason,
    };
    let all: Vec<f64> =
        o.zf.iter()
            .chain(&o.xf)
            .chain(o.x_tilde_3.iter())
            .chain(&[o.omega_v, o.omega_tilde])
            .chain(&o.start)
            .copied()
            .collect();
    if let Some(v) = all.iter().find(|v| !v.is_finite()) {
        return Err(inv(
            "values",
            format!("{v} is not finite; give finite numbers"),
        ));
    }
    if o.omega_v <= 0.0 || o.omega_tilde <= 0.0 {
        return Err(inv(
            "frequencies",
            format!(
                "omega_v = {} and omega_tilde = {} must be > 0",
                o.omega_v, o.omega_tilde
            ),
        ));
    }
    let k = o.k;
    if k.iter().any(|&v| v < 2) || k[0] == k[1] || k[2] == k[1] || k[3] == k[0] {
        return Err(inv(
            "k",
            format!(
                "{k:?}: the sphere family needs k1, k2, k31, k32 > 1 with k1 != k2, k31 != k2 and k32 != k1 \
                 (otherwise w, s or the integrals I_ij are not those of the design)"
            ),
        ));
    }
    let qn = o.start.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (qn - 1.0).abs() > 1e-9 {
        return Err(inv(
            "start",
            format!("the start quaternion has norm {qn}, not 1"),
        ));
    }
    let zn = o.zf.iter().map(|v| v * v).sum::<f64>().sqrt();
    if zn >= std::f64::consts::PI {
        return Err(inv(
            "zf",
            format!(
                "|zf| = {zn} must be below π (the planner is perturbative: keep maneuvers small)"
            ),
        ));
    }
    Ok(())
}

/// Plan the maneuver (Re, 0) → (Re expm(ẑf), xf) by the two-stage
/// perturbative method (see the module docs).
///
/// ```
/// use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot};
/// use nonholonomic_models::chaplygin::perturbation::{plan_perturbative, PerturbationOptions};
/// let sphere = ChaplyginRobot::new(ChaplyginParams::paper_sphere())?;
/// // The paper's pure rotation (Sec. 6.1.2), x̃ = 0.
/// let opts = PerturbationOptions { zf: [0.006, -0.006, 0.006], x_tilde_3: Some(0.0), ..Default::default() };
/// let plan = plan_perturbative(&sphere, &opts)?;
/// assert!((plan.a[0] - 0.2965).abs() < 1e-4 && (plan.b[1] - 0.013949).abs() < 1e-6);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn plan_perturbative(
    robot: &ChaplyginRobot,
    o: &PerturbationOptions,
) -> Result<PerturbativePlan, PerturbationError> {
    validate(robot, o)?;
    let p = robot.params();
    let re = quat_to_matrix(&o.start);
    let gamma_e = re[2];
    let mrc = p.com.map(|c| c * p.mass);
    let off = cross(&gamma_e, &mrc);
    if off
        .iter()
        .any(|v| v.abs() > 1e-12 * p.mass * (1.0 + p.com.iter().map(|c| c.abs()).sum::<f64>()))
    {
        return Err(PerturbationError::Invalid {
            what: "start".into(),
            reason: format!(
                "the start attitude is not an equilibrium: Γe × ρ_c = ({:.3e}, {:.3e}, {:.3e}) ≠ 0; \
                 start with the centre of mass on the vertical through the centre",
                off[0] / p.mass,
                off[1] / p.mass,
                off[2] / p.mass
            ),
        });
    }
    let family = o.family.unwrap_or(if p.com == [0.0; 3] {
        Family::Sphere
    } else {
        Family::Top
    });
    // xf = −a e₃ × Re x̃  ⇔  Re x̃ = (−xf₂/a, xf₁/a, c).
    let a_r = p.radius;
    let spatial = |c: f64| [-o.xf[1] / a_r, o.xf[0] / a_r, c];
    let to_body = |y: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| (0..3).map(|r| re[r][i] * y[r]).sum())
    };
    let mut best: Option<(f64, [usize; 3], f64)> = None;
    for (pi, perm) in PERMS.iter().enumerate() {
        let rob = relabelled(robot, *perm);
        let geo = geometry(&rob, &gamma_e);
        let nu_of = |c: f64| -> Option<[f64; 3]> {
            let xt = to_body(spatial(c));
            let d: [f64; 3] = std::array::from_fn(|k| xt[k] - o.zf[k]);
            solve_cols(&geo.pe, &d)
                .map(|i| i.map(|v| v * o.omega_v * o.omega_v / std::f64::consts::PI))
        };
        if nu_of(0.0).is_none() {
            let m = [
                [geo.pe[0][0], geo.pe[1][0], geo.pe[2][0]],
                [geo.pe[0][1], geo.pe[1][1], geo.pe[2][1]],
                [geo.pe[0][2], geo.pe[1][2], geo.pe[2][2]],
            ];
            return Err(PerturbationError::Singular {
                what: "Pe = [A1×A2, A1×A3, A2×A3] at Γe".into(),
                det: det3(&m),
                hint: "the rotors' connection A(Γe) must be nonsingular (three independent rotor axes)".into(),
            });
        }
        let c = match o.x_tilde_3 {
            Some(c) => c,
            None => minimise_cost(
                |c| nu_of(c).map_or(f64::INFINITY, |n| amplitude_cost(&n)),
                &o.zf,
                &o.xf,
                a_r,
            ),
        };
        let cost = nu_of(c).map_or(f64::INFINITY, |n| amplitude_cost(&n));
        // Keep the model's labels unless they fail (ν₁ = 0).
        if pi == 0 && cost.is_finite() {
            best = Some((cost, *perm, c));
            break;
        }
        if cost.is_finite() && best.is_none_or(|b| cost < b.0) {
            best = Some((cost, *perm, c));
        }
    }
    let Some((_, perm, c)) = best else {
        return Err(PerturbationError::Unsupported(
            "found no rotor labelling with ν1 ≠ 0 (cannot happen for ν ≠ 0)".into(),
        ));
    };
    let rob = relabelled(robot, perm);
    let geo = geometry(&rob, &gamma_e);
    let x_tilde = to_body(spatial(c));
    let d: [f64; 3] = std::array::from_fn(|k| x_tilde[k] - o.zf[k]);
    let i_star = solve_cols(&geo.pe, &d).ok_or_else(|| PerturbationError::Singular {
        what: "Pe = [A1×A2, A1×A3, A2×A3] at Γe".into(),
        det: 0.0,
        hint: "the rotors' connection A(Γe) must be nonsingular".into(),
    })?;
    let nu = i_star.map(|v| v * o.omega_v * o.omega_v / std::f64::consts::PI);
    let nu_norm = nu.iter().map(|v| v * v).sum::<f64>().sqrt();
    let skip = nu_norm <= 1e-300
        || d.iter()
            .all(|v| v.abs() <= 1e-15 * (1.0 + x_tilde.iter().map(|x| x.abs()).sum::<f64>()));
    let a = if skip { [0.0; 4] } else { amplitudes(&nu) };
    let t1 = if skip {
        0.0
    } else {
        2.0 * std::f64::consts::PI / o.omega_v
    };
    let z1: [f64; 3] = std::array::from_fn(|r| (0..3).map(|c| geo.dae[c][r] * i_star[c]).sum());
    // Γ₁ = (Re expm(ẑ₁))ᵀ e₃.
    let q1 = quat_mul(&o.start, &quat_exp(&z1));
    let gamma1 = quat_to_matrix(&q1)[2];
    let conn1 = connection_at(&rob, &gamma1);
    let dz: [f64; 3] = std::array::from_fn(|k| o.zf[k] - z1[k]);
    let ds = solve_cols(&conn1.a, &dz).ok_or_else(|| PerturbationError::Singular {
        what: "A(Γ1), the rotors' connection after stage 1".into(),
        det: det3(&conn1.a),
        hint: "the rotor axes must be independent (three rotors with a nonsingular M12)".into(),
    })?;
    let b = ds.map(|v| -o.omega_tilde / (2.0 * std::f64::consts::PI) * v);
    let stage1 = if skip {
        [Vec::new(), Vec::new(), Vec::new()]
    } else {
        stage1_terms(family, &a, &o.k, o.omega_v)
    };
    let stage2 = std::array::from_fn(|i| {
        vec![Term {
            c: b[i],
            k: 1.0,
            omega: o.omega_tilde,
            cosine: false,
        }]
    });
    let (half_ddelta, gravity_gain) = transformation(&rob, &geo);
    Ok(PerturbativePlan {
        a,
        b,
        x_tilde,
        k: o.k,
        omega_v: o.omega_v,
        omega_tilde: o.omega_tilde,
        t1,
        horizon: t1 + 2.0 * std::f64::consts::PI / o.omega_tilde,
        family,
        i_star,
        relabel: perm,
        z1_predicted: z1,
        stage1,
        stage2,
        half_ddelta,
        gravity_gain,
    })
}

/// Minimise a cost of x̃₃ by a scan and golden-section refinement.
fn minimise_cost(cost: impl Fn(f64) -> f64, zf: &[f64; 3], xf: &[f64; 2], a: f64) -> f64 {
    let scale = zf
        .iter()
        .chain(xf.iter().map(|v| v / a).collect::<Vec<_>>().iter())
        .map(|v| v.abs())
        .fold(0.0, f64::max)
        .max(1e-12);
    let n = 400;
    let (lo, hi) = (-4.0 * scale, 4.0 * scale);
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..=n {
        let c = lo + (hi - lo) * i as f64 / n as f64;
        let v = cost(c);
        if v < best.0 {
            best = (v, c);
        }
    }
    let h = (hi - lo) / n as f64;
    let (mut l, mut r) = (best.1 - h, best.1 + h);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let (m1, m2) = (r - g * (r - l), l + g * (r - l));
        if cost(m1) < cost(m2) {
            r = m2;
        } else {
            l = m1;
        }
    }
    let c = 0.5 * (l + r);
    if cost(c) <= best.0 { c } else { best.1 }
}

/// ½ DΔ_ij(Γe) and m_T g Mt₂₁(Γe) h_i (§5.3).
fn transformation(rob: &ChaplyginRobot, geo: &Geometry) -> ([[[f64; 3]; 3]; 3], [[f64; 3]; 3]) {
    let p = rob.params();
    let (a, delta, ge) = (&geo.conn.a, &geo.conn.delta, &geo.gamma_e);
    // Δ⁻¹ by columns.
    let dcols: [[f64; 3]; 3] = std::array::from_fn(|c| std::array::from_fn(|r| delta[r][c]));
    let dinv = |v: &[f64; 3]| solve_cols(&dcols, v).unwrap_or([f64::NAN; 3]);
    // ∂Δ_i/∂Γ (A_j × Γ): column i of ∂Δ[A_j × Γ].
    let mut half = [[[0.0; 3]; 3]; 3];
    let ddelta: Vec<[[f64; 3]; 3]> = (0..3)
        .map(|j| connection_derivative(rob, ge, &cross(&a[j], ge)).1)
        .collect();
    for i in 0..3 {
        for j in 0..3 {
            let col =
                |m: &[[f64; 3]; 3], c: usize| -> [f64; 3] { std::array::from_fn(|r| m[r][c]) };
            let (di, dj) = (col(&ddelta[j], i), col(&ddelta[i], j));
            let s: [f64; 3] = std::array::from_fn(|r| di[r] + dj[r]);
            half[i][j] = dinv(&s).map(|v| 0.5 * v);
        }
    }
    // Mt₂₁ = −Δ⁻¹ Aᵀ, h_i = Γe × (ρ_c × A_i).
    let mut gain = [[0.0; 3]; 3];
    if p.gravity != 0.0 && p.com != [0.0; 3] {
        for (i, gi) in gain.iter_mut().enumerate() {
            let h = cross(ge, &cross(&p.com, &a[i]));
            let at_h: [f64; 3] = std::array::from_fn(|k| (0..3).map(|r| a[k][r] * h[r]).sum());
            *gi = dinv(&at_h).map(|v| -v * p.mass * p.gravity);
        }
    }
    (half, gain)
}

impl PerturbativePlan {
    /// (v, w, s, v⁽³⁾, v⁽⁴⁾) of each planner rotor at time t.
    pub fn signals(&self, t: f64) -> [[f64; 5]; 3] {
        let mut out = [[0.0; 5]; 3];
        let t1 = self.t1;
        for (i, o) in out.iter_mut().enumerate() {
            let at = |terms: &[Term], tau: f64| -> [f64; 5] {
                let mut acc = [0.0; 5];
                for term in terms {
                    let e = term.eval(tau);
                    acc.iter_mut().zip(e).for_each(|(a, v)| *a += v);
                }
                acc
            };
            if t <= t1 {
                *o = at(&self.stage1[i], t);
            } else {
                let end1 = at(&self.stage1[i], t1);
                let tau = (t - t1).min(self.horizon - t1);
                let s2 = at(&self.stage2[i], tau);
                // Continue stage 1's end values (zero by design) polynomially.
                let v = if t <= self.horizon { s2[0] } else { 0.0 };
                *o = [
                    v,
                    end1[1] + s2[1],
                    end1[2] + end1[1] * tau + s2[2],
                    end1[3] + end1[2] * tau + 0.5 * end1[1] * tau * tau + s2[3],
                    end1[4] + end1[3] * tau + 0.5 * end1[2] * tau * tau + s2[4],
                ];
            }
        }
        out
    }

    /// The planner's input ũ(t) in the MODEL's rotor labels (u = Δ(Γ) ũ).
    pub fn shape_input(&self, t: f64) -> [f64; 3] {
        let sg = self.signals(t);
        let mut ut = [0.0; 3];
        for k in 0..3 {
            let mut v = sg[k][0];
            for i in 0..3 {
                for j in 0..3 {
                    v += self.half_ddelta[i][j][k] * sg[i][1] * sg[j][1];
                }
                v -= self.gravity_gain[i][k] * sg[i][2];
            }
            ut[k] = v;
        }
        let mut out = [0.0; 3];
        for k in 0..3 {
            out[self.relabel[k]] = ut[k];
        }
        out
    }

    /// I_ij(T₁) predicted by the family, π/ω_v² (−a₁a₂, −a₁a₃₂, a₂a₃₁).
    pub fn predicted_integrals(&self) -> [f64; 3] {
        let c = std::f64::consts::PI / (self.omega_v * self.omega_v);
        [
            -c * self.a[0] * self.a[1],
            -c * self.a[0] * self.a[3],
            c * self.a[1] * self.a[2],
        ]
    }
}

/// The outcome of simulating a plan on the full nonlinear dynamics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ManeuverResult {
    /// z(T) = log(Reᵀ R(T)).
    pub z_final: [f64; 3],
    /// x(T).
    pub x_final: [f64; 2],
    /// ‖ω(T)‖∞.
    pub omega_final_inf: f64,
    /// ‖ṙ(T)‖∞.
    pub rdot_final_inf: f64,
    /// ‖(z, x)(T) − (zf, xf)‖₂.
    pub configuration_error: f64,
    /// ‖(z − zf, x − xf, ω, ṙ)(T)‖₂: everything a maneuver should zero.
    pub output_error: f64,
    /// ∫|u|² dt of the applied torques (trapezoid on the samples).
    pub control_energy: f64,
}

/// Summarise the final state of a maneuver from rest at `start`.
pub fn maneuver_result(
    robot: &ChaplyginRobot,
    tr: &Trajectory,
    start: &[f64; 4],
    zf: &[f64; 3],
    xf: &[f64; 2],
    torques: &[Vec<f64>],
) -> ManeuverResult {
    let energy =
        tr.t.windows(2)
            .zip(torques.windows(2))
            .map(|(t, u)| {
                let e0: f64 = u[0].iter().map(|v| v * v).sum();
                let e1: f64 = u[1].iter().map(|v| v * v).sum();
                0.5 * (t[1] - t[0]) * (e0 + e1)
            })
            .sum();
    final_state_result(robot, tr.final_state(), start, zf, xf, energy)
}

/// [`maneuver_result`] from the final state `q` of a maneuver from rest at
/// `start` alone, with its control energy given.
pub fn final_state_result(
    robot: &ChaplyginRobot,
    q: &[f64],
    start: &[f64; 4],
    zf: &[f64; 3],
    xf: &[f64; 2],
    control_energy: f64,
) -> ManeuverResult {
    let n = robot.actuators();
    let z = robot.exponential_coordinates(q, start);
    let x = [q[super::POS], q[super::POS + 1]];
    let inf = |s: &[f64]| s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = z
        .iter()
        .zip(zf)
        .chain(x.iter().zip(xf))
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    ManeuverResult {
        z_final: z,
        x_final: x,
        omega_final_inf: inf(&q[super::OMEGA..super::OMEGA + 3]),
        rdot_final_inf: inf(&q[SHAPE + n..SHAPE + 2 * n]),
        configuration_error: err,
        output_error: (err * err
            + q[super::OMEGA..super::OMEGA + 3]
                .iter()
                .chain(&q[SHAPE + n..SHAPE + 2 * n])
                .map(|v| v * v)
                .sum::<f64>())
        .sqrt(),
        control_energy,
    }
}

/// Simulate a plan on the full dynamics with u = Δ(Γ(t)) ũ(t), from rest at
/// the plan's start. Returns the trajectory (its `u` = the applied torques).
pub fn simulate_plan(
    robot: &ChaplyginRobot,
    plan: &PerturbativePlan,
    start: &[f64; 4],
    samples: usize,
    opts: &IntegratorOptions,
) -> Result<Trajectory, PerturbationError> {
    let times = uniform_times(plan.horizon, samples);
    simulate_plan_at(robot, plan, start, &times, opts)
}

/// [`simulate_plan`] sampled at the given `times` (non-decreasing, within
/// [0, T]; exact integrator stops).
pub fn simulate_plan_at(
    robot: &ChaplyginRobot,
    plan: &PerturbativePlan,
    start: &[f64; 4],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Trajectory, PerturbationError> {
    let shaped = robot.with_shape_inputs();
    let mut q0 = vec![0.0; robot.nx()];
    q0[..4].copy_from_slice(start);
    let law = |t: f64, _q: &[f64], u: &mut [f64]| u.copy_from_slice(&plan.shape_input(t));
    let mut tr = simulate_law_at(&shaped, &q0, plan.horizon, law, &[plan.t1], times, opts)?;
    // Report the torques actually applied, u = Δ(Γ) ũ.
    for (q, u) in tr.q.iter().zip(tr.u.iter_mut()) {
        let gamma = robot.gamma(q);
        let (_, d) = robot.connection(&gamma, &q[SHAPE..SHAPE + 3]);
        let ut = [u[0], u[1], u[2]];
        for r in 0..3 {
            u[r] = (0..3).map(|c| d[r * 3 + c] * ut[c]).sum();
        }
    }
    Ok(tr)
}
