//! The mechanical system of the module docs (Sec. 4): the robot as a
//! first-order control-affine system whose input fields are the vertical
//! lifts Yᵢ^lift, Y_g^lift, the configuration fields built from them by
//! symmetric products ⟨X : Y⟩^lift = [X^lift, [Z, Y^lift]] (exact, by nested
//! forward-mode AD), the products at q_e, and the mass-matrix blocks M₁₁,
//! M₁₂ at (Γ_e, r = 0) that the checks of Sec. 5 use.

use std::fmt;

use nalgebra::Matrix3;
use nonholonomic::analysis::{Field, eval_field};
use nonholonomic::system::{ControlAffine, Scalar};
use num_dual::Dual;
use serde::Serialize;

use super::instances::attitude_for;
use super::numerics::dot;
use crate::chaplygin::{Actuators, ChaplyginError, ChaplyginRobot, OMEGA, SHAPE};

/// A configuration vector field of the mechanical system, in quasi-velocity
/// components (ω, ṙ), built from the inputs and gravity by symmetric products.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum SymField {
    /// Yᵢ = [−Aᵢ; eᵢ] (0-based index).
    Input(usize),
    /// Y_g = M⁻¹[m_T g Γ × ρ_c; 0].
    Gravity,
    /// The symmetric product ⟨X : Y⟩.
    Product(Box<SymField>, Box<SymField>),
}

impl SymField {
    /// ⟨a : b⟩.
    pub fn product(a: SymField, b: SymField) -> SymField {
        SymField::Product(Box::new(a), Box::new(b))
    }

    /// The vertical lift as a bracket of the first-order system's fields
    /// (inputs 0..n are Yᵢ^lift, input n is Y_g^lift):
    /// ⟨X:Y⟩^lift = [X^lift, [Z, Y^lift]].
    pub fn lifted(&self, n: usize) -> Field {
        match self {
            SymField::Input(i) => Field::Input(*i),
            SymField::Gravity => Field::Input(n),
            SymField::Product(x, y) => {
                Field::bracket(x.lifted(n), Field::bracket(Field::Drift, y.lifted(n)))
            }
        }
    }
}

impl fmt::Display for SymField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SymField::Input(i) => write!(f, "Y{}", i + 1),
            SymField::Gravity => write!(f, "Yg"),
            SymField::Product(a, b) => write!(f, "<{a}:{b}>"),
        }
    }
}

/// The robot as a first-order mechanical control system (module docs): drift
/// Z = robot drift with the sliders' weight held by their actuators, input
/// fields Y₁^lift … Yₙ^lift and Y_g^lift (input n). State layout as the
/// robot's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MechanicalSystem {
    torque: ChaplyginRobot,
    shaped: ChaplyginRobot,
    n: usize,
}

impl MechanicalSystem {
    /// Build it from a robot (either input convention).
    pub fn new(robot: &ChaplyginRobot) -> Result<Self, ChaplyginError> {
        let torque = ChaplyginRobot::new(robot.params().clone())?;
        let shaped = torque.with_shape_inputs();
        Ok(Self {
            n: torque.actuators(),
            torque,
            shaped,
        })
    }

    /// The robot (torque inputs).
    pub fn robot(&self) -> &ChaplyginRobot {
        &self.torque
    }

    /// Dimension 3 + n of the quasi-velocity ξ = (ω, ṙ).
    pub fn velocity_dim(&self) -> usize {
        3 + self.n
    }

    /// The state at rest with Γ = `gamma` (normalised), x = 0, r = 0.
    pub fn rest_state(&self, gamma: &[f64; 3]) -> Vec<f64> {
        let mut q = vec![0.0; self.nx()];
        q[..4].copy_from_slice(&attitude_for(gamma));
        q
    }

    /// The (ω, ṙ) rows of a state-space vector.
    pub fn velocity_part<S: Copy>(&self, v: &[S]) -> Vec<S> {
        let rate = SHAPE + self.n;
        v[OMEGA..OMEGA + 3]
            .iter()
            .chain(&v[rate..rate + self.n])
            .copied()
            .collect()
    }

    /// The field `field` at the state `q` in quasi-velocity components
    /// (exact: nested forward-mode AD of the lifted brackets).
    pub fn eval(&self, field: &SymField, q: &[f64]) -> nonholonomic::Result<Vec<f64>> {
        let v = eval_field(self, &field.lifted(self.n), q)?;
        Ok(self.velocity_part(&v))
    }

    /// 𝒜 = ∂Y_g/∂q at `q` as a map on quasi-velocities (columns 𝒜eₖ):
    /// 𝒜X = d/dε Y_g(q + ε q̇(X)), q̇(X) the configuration rates of the
    /// velocity X. At an equilibrium (Y_g(q) = 0), ⟨Y_g : X⟩(q) = 𝒜 X(q).
    pub fn gravity_jacobian(&self, q: &[f64]) -> Vec<Vec<f64>> {
        (0..self.velocity_dim())
            .map(|k| {
                let rates = self.configuration_rates(q, k);
                let qd: Vec<Dual<f64>> = q
                    .iter()
                    .zip(&rates)
                    .map(|(a, b)| Dual::new(*a, *b))
                    .collect();
                self.velocity_part(&self.gravity(&qd))
                    .iter()
                    .map(|d| d.eps)
                    .collect()
            })
            .collect()
    }

    /// Configuration rates (velocity rows zero) of the unit quasi-velocity eₖ
    /// at the configuration of `q`.
    fn configuration_rates(&self, q: &[f64], k: usize) -> Vec<f64> {
        let mut state = self.at_rest(q);
        let row = if k < 3 {
            OMEGA + k
        } else {
            SHAPE + self.n + k - 3
        };
        state[row] = 1.0;
        let mut f = vec![0.0; self.nx()];
        let mut g = vec![0.0; self.nx() * self.n];
        self.torque.fields(&state, &mut f, &mut g);
        for v in self.velocity_part_indices() {
            f[v] = 0.0;
        }
        f
    }

    fn velocity_part_indices(&self) -> impl Iterator<Item = usize> {
        (OMEGA..OMEGA + 3).chain(SHAPE + self.n..SHAPE + 2 * self.n)
    }

    /// `q` with the velocity rows set to zero.
    fn at_rest<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let mut s = q.to_vec();
        for v in self.velocity_part_indices() {
            s[v] = S::from(0.0);
        }
        s
    }

    /// Drift with the sliders' weight held: f + Σₖ gₖ^torque · g mₖ νₖ·Γ.
    fn drift<S: Scalar>(&self, q: &[S], f: &mut [S]) {
        let (nx, n) = (self.nx(), self.n);
        let mut g = vec![S::from(0.0); nx * n];
        self.torque.fields(q, f, &mut g);
        let hold = self.slider_hold(q);
        for (row, fr) in f.iter_mut().enumerate() {
            for (k, h) in hold.iter().enumerate() {
                *fr += g[row * n + k] * *h;
            }
        }
    }

    /// The actuator forces g mₖ νₖ·Γ that hold the sliders (empty for rotors).
    fn slider_hold<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let p = self.torque.params();
        let Actuators::Sliders { axes, masses, .. } = &p.actuators else {
            return Vec::new();
        };
        let gamma = self.torque.gamma(q);
        axes.iter()
            .zip(masses)
            .map(|(nu, m)| {
                let d = gamma[0] * S::from(nu[0])
                    + gamma[1] * S::from(nu[1])
                    + gamma[2] * S::from(nu[2]);
                d * S::from(p.gravity * m)
            })
            .collect()
    }

    /// Y_g^lift at the configuration of `q`: the drift at zero velocity.
    fn gravity<S: Scalar>(&self, q: &[S]) -> Vec<S> {
        let rest = self.at_rest(q);
        let mut f = vec![S::from(0.0); self.nx()];
        self.drift(&rest, &mut f);
        f
    }
}

impl ControlAffine for MechanicalSystem {
    fn nx(&self) -> usize {
        self.torque.nx()
    }
    fn nu(&self) -> usize {
        self.n + 1
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let (nx, n, m) = (self.nx(), self.n, self.n + 1);
        self.drift(q, f);
        let mut scratch = vec![S::from(0.0); nx];
        let mut y = vec![S::from(0.0); nx * n];
        self.shaped.fields(q, &mut scratch, &mut y);
        let yg = self.gravity(q);
        for row in 0..nx {
            g[row * m..row * m + n].copy_from_slice(&y[row * n..row * n + n]);
            g[row * m + n] = yg[row];
        }
    }
    fn state_names(&self) -> Vec<String> {
        self.torque.state_names()
    }
    fn input_names(&self) -> Vec<String> {
        let mut v: Vec<String> = (1..=self.n).map(|i| format!("Y{i}")).collect();
        v.push("Yg".into());
        v
    }
}

/// The symmetric products at q_e: Yᵢ, ⟨Yᵢ:Yⱼ⟩ (i ≤ j, row-major) and ⟨Y_g:Yᵢ⟩.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Products {
    /// Yᵢ(q_e).
    pub y: Vec<Vec<f64>>,
    /// ⟨Yᵢ:Yⱼ⟩(q_e), `yy[i][j]` (symmetric).
    pub yy: Vec<Vec<Vec<f64>>>,
    /// ⟨Y_g:Yᵢ⟩(q_e).
    pub gy: Vec<Vec<f64>>,
    /// Y_g(q_e).
    pub yg: Vec<f64>,
}

/// Evaluate [`Products`] at the state `q`.
pub fn products(mech: &MechanicalSystem, q: &[f64]) -> nonholonomic::Result<Products> {
    let n = mech.robot().actuators();
    let inp = SymField::Input;
    let y = (0..n)
        .map(|i| mech.eval(&inp(i), q))
        .collect::<Result<_, _>>()?;
    let mut yy = vec![vec![Vec::new(); n]; n];
    for i in 0..n {
        for j in i..n {
            let v = mech.eval(&SymField::product(inp(i), inp(j)), q)?;
            yy[j][i] = v.clone();
            yy[i][j] = v;
        }
    }
    let gy = (0..n)
        .map(|i| mech.eval(&SymField::product(SymField::Gravity, inp(i)), q))
        .collect::<Result<_, _>>()?;
    let yg = mech.eval(&SymField::Gravity, q)?;
    Ok(Products { y, yy, gy, yg })
}

/// The columns M₁₂(1), M₁₂(2) of M(Γ_e, 0).
pub(super) fn two_columns(robot: &ChaplyginRobot, gamma_e: &[f64; 3]) -> [[f64; 3]; 2] {
    let n = robot.actuators();
    let m = robot.mass_matrix(gamma_e, &vec![0.0; n]);
    let d = 3 + n;
    let col = |i: usize| [m[3 + i], m[d + 3 + i], m[2 * d + 3 + i]];
    [col(0), col(1)]
}

/// The block M₁₁ of M(Γ_e, 0).
pub(super) fn m11(robot: &ChaplyginRobot, gamma_e: &[f64; 3]) -> Matrix3<f64> {
    let n = robot.actuators();
    let m = robot.mass_matrix(gamma_e, &vec![0.0; n]);
    let d = 3 + n;
    Matrix3::from_fn(|r, c| m[r * d + c])
}

/// The top three rows of M(Γ_e, 0) v.
pub(super) fn top_block(robot: &ChaplyginRobot, gamma_e: &[f64; 3], v: &[f64]) -> Vec<f64> {
    let n = robot.actuators();
    let m = robot.mass_matrix(gamma_e, &vec![0.0; n]);
    let d = 3 + n;
    (0..3).map(|r| dot(&m[r * d..(r + 1) * d], v)).collect()
}
