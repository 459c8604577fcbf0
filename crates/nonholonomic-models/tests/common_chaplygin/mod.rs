//! An independent formulation of the multibody Chaplygin sphere/top, written
//! from scratch for the tests (it shares no formula with the reduced model in
//! `nonholonomic_models::chaplygin`).
//!
//! The system is a collection of bodies (a base, rigid rotors, point-mass
//! sliders, or one carrier body with abstract gyrostatic rotors), all
//! described in the frame of the base, whose origin is the ball's geometric
//! centre C. The unknowns are the accelerations (ω̇, r̈), the body-frame
//! acceleration V̇ of C and the contact force λ ∈ ℝ³; the equations are
//!
//! - Newton: Σₖ mₖ aₖ = −m_T g Γ + λ,
//! - Euler about C: Σₖ (xₖ × mₖ aₖ + Ḣₖ) = Σₖ xₖ × (−mₖ g Γ) + (−aΓ) × λ,
//! - Kane's equation of each shape coordinate rᵢ (partial velocities νₖᵢ and
//!   partial angular velocities βₖᵢ, generalized force uᵢ),
//! - the rolling constraint V = a ω × Γ differentiated:
//!   V̇ = a ω̇ × Γ + a ω × (Γ × ω),
//!
//! with aₖ the inertial acceleration of body k's centre of mass and Ḣₖ the
//! inertial rate of its angular momentum about that centre (both in base
//! components). They form one linear system, solved by LU with full pivoting.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Vector3};

/// A 3-vector.
pub type V = Vector3<f64>;
/// A 3×3 matrix.
pub type M3 = Matrix3<f64>;

/// v̂ (v̂ w = v × w).
pub fn hat(v: &V) -> M3 {
    M3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// The parallel-axis term |x|² I − x xᵀ (inertia of a unit mass at x).
pub fn parallel_axis(x: &V) -> M3 {
    M3::identity() * x.norm_squared() - x * x.transpose()
}

/// The rotation matrix of a unit quaternion (w, x, y, z) by Rodrigues' form
/// R = (w² − v·v) I + 2 v vᵀ + 2 w v̂.
pub fn rotation(q: &[f64]) -> M3 {
    let (w, v) = (q[0], V::new(q[1], q[2], q[3]));
    M3::identity() * (w * w - v.norm_squared()) + 2.0 * v * v.transpose() + 2.0 * w * hat(&v)
}

/// The time derivative of [`rotation`] along a quaternion velocity `qd`.
pub fn rotation_rate(q: &[f64], qd: &[f64]) -> M3 {
    let (w, v) = (q[0], V::new(q[1], q[2], q[3]));
    let (wd, vd) = (qd[0], V::new(qd[1], qd[2], qd[3]));
    M3::identity() * (2.0 * (w * wd - v.dot(&vd)))
        + 2.0 * (vd * v.transpose() + v * vd.transpose())
        + 2.0 * wd * hat(&v)
        + 2.0 * w * hat(&vd)
}

/// One body of the system.
#[derive(Debug, Clone)]
pub struct Body {
    /// Mass.
    pub mass: f64,
    /// Centre of mass at r = 0, relative to C (base frame).
    pub com0: V,
    /// Rails: the centre of mass is `com0 + Σᵢ rᵢ rails[i]` (n entries).
    pub rails: Vec<V>,
    /// Inertia about the body's own centre of mass (base frame). For a body
    /// that spins relative to the base it must be invariant under that spin
    /// (an axisymmetric rotor), so that it is constant in the base frame.
    pub inertia: M3,
    /// Spin axes: the body's angular velocity is ω + Σᵢ ṙᵢ spins[i] (n entries).
    pub spins: Vec<V>,
    /// Abstract gyrostatic rotors carried by this body (empty or n entries):
    /// (cᵢ, dᵢ) add ω·Σ ṙᵢ cᵢ + ½ Σ dᵢ ṙᵢ² to the kinetic energy.
    pub gyro: Vec<(V, f64)>,
}

impl Body {
    /// A rigid body fixed to the base (n shape coordinates).
    pub fn fixed(mass: f64, com: V, inertia: M3, n: usize) -> Self {
        Self {
            mass,
            com0: com,
            rails: vec![V::zeros(); n],
            inertia,
            spins: vec![V::zeros(); n],
            gyro: Vec::new(),
        }
    }
}

/// The multibody system rolling on the plane.
#[derive(Debug, Clone)]
pub struct Multibody {
    /// Ball radius a.
    pub radius: f64,
    /// Gravity g (−g e₃ spatial).
    pub gravity: f64,
    /// Number n of shape coordinates.
    pub n: usize,
    /// The bodies.
    pub bodies: Vec<Body>,
}

/// The solution of the Newton–Euler system at one state.
#[derive(Debug, Clone)]
pub struct Response {
    /// ω̇ (base frame).
    pub omega_dot: V,
    /// r̈.
    pub r_ddot: Vec<f64>,
    /// V̇, the body-frame rate of the velocity of C.
    pub v_dot: V,
    /// The contact force λ (base frame).
    pub contact_force: V,
}

/// A 3-vector expression linear in the unknowns z: `c z + k`.
struct Lin {
    c: Matrix3xX<f64>,
    k: V,
}

impl Lin {
    fn constant(k: V, dim: usize) -> Self {
        Self {
            c: Matrix3xX::zeros(dim),
            k,
        }
    }
    /// The unknown block z[at..at + 3].
    fn unknown(at: usize, dim: usize) -> Self {
        let mut c = Matrix3xX::zeros(dim);
        for r in 0..3 {
            c[(r, at + r)] = 1.0;
        }
        Self { c, k: V::zeros() }
    }
    /// M · self for a constant matrix M.
    fn times(&self, m: &M3) -> Self {
        Self {
            c: m * &self.c,
            k: m * self.k,
        }
    }
    fn scaled(&self, s: f64) -> Self {
        Self {
            c: &self.c * s,
            k: self.k * s,
        }
    }
    fn plus(&self, o: &Self) -> Self {
        Self {
            c: &self.c + &o.c,
            k: self.k + o.k,
        }
    }
    /// Add v · (unknown scalar z[at]).
    fn plus_scalar_unknown(mut self, v: &V, at: usize) -> Self {
        for r in 0..3 {
            self.c[(r, at)] += v[r];
        }
        self
    }
}

/// The assembled linear system A z = b₀ + B u.
pub struct Assembled {
    /// A ((9 + n) × (9 + n)).
    pub a: DMatrix<f64>,
    /// b₀.
    pub b0: DVector<f64>,
    /// B ((9 + n) × n).
    pub b: DMatrix<f64>,
}

impl Multibody {
    /// Total mass.
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// Centre of mass at shape r, relative to C.
    pub fn com(&self, r: &[f64]) -> V {
        let mut s = V::zeros();
        for b in &self.bodies {
            s += b.mass * self.position(b, r);
        }
        s / self.total_mass()
    }

    /// Locked inertia about C at shape r.
    pub fn locked_inertia(&self, r: &[f64]) -> M3 {
        let mut j = M3::zeros();
        for b in &self.bodies {
            j += b.inertia + b.mass * parallel_axis(&self.position(b, r));
        }
        j
    }

    fn position(&self, b: &Body, r: &[f64]) -> V {
        let mut x = b.com0;
        for (ri, rail) in r.iter().zip(&b.rails) {
            x += *ri * rail;
        }
        x
    }

    /// Assemble the Newton–Euler–Kane system at attitude `rot` (body →
    /// spatial), angular velocity ω, shape r and rate ṙ. Unknowns
    /// z = [ω̇ (3), r̈ (n), V̇ (3), λ (3)].
    pub fn assemble(&self, rot: &M3, omega: &V, r: &[f64], rdot: &[f64]) -> Assembled {
        let n = self.n;
        let dim = 9 + n;
        let (iw, ir, iv, il) = (0, 3, 3 + n, 6 + n);
        let (a, g) = (self.radius, self.gravity);
        let gamma: V = rot.transpose() * V::z();
        let vel_c = a * omega.cross(&gamma);
        let mt = self.total_mass();

        let omega_dot = Lin::unknown(iw, dim);
        let v_dot = Lin::unknown(iv, dim);
        let lambda = Lin::unknown(il, dim);

        let mut force = lambda
            .scaled(-1.0)
            .plus(&Lin::constant(mt * g * gamma, dim));
        let mut moment = lambda.times(&hat(&(a * gamma)));
        // Shape rows: coefficient rows and constants.
        let mut shape_c = DMatrix::<f64>::zeros(n, dim);
        let mut shape_k = DVector::<f64>::zeros(n);

        for body in &self.bodies {
            let m = body.mass;
            let x = self.position(body, r);
            let mut xdot = V::zeros();
            let mut spin = *omega;
            let mut h = V::zeros();
            for (i, &rd) in rdot.iter().enumerate().take(n) {
                xdot += rd * body.rails[i];
                spin += rd * body.spins[i];
                if let Some((c, _)) = body.gyro.get(i) {
                    h += rd * c;
                }
            }
            // Acceleration of the centre of mass:
            // a = V̇ + ω̇ × x + ẍ + ω × ẋ + ω × (V + ω × x + ẋ).
            let vel = vel_c + omega.cross(&x) + xdot;
            let mut acc = v_dot
                .plus(&omega_dot.times(&hat(&x)).scaled(-1.0))
                .plus(&Lin::constant(omega.cross(&xdot) + omega.cross(&vel), dim));
            for i in 0..n {
                acc = acc.plus_scalar_unknown(&body.rails[i], ir + i);
            }
            // Rate of angular momentum about the centre of mass:
            // Ḣ = I (ω̇ + Σ r̈ᵢ βᵢ) + Σ r̈ᵢ cᵢ + ω × (I Ω + h).
            let mut hdot = omega_dot
                .times(&body.inertia)
                .plus(&Lin::constant(omega.cross(&(body.inertia * spin + h)), dim));
            for i in 0..n {
                hdot = hdot.plus_scalar_unknown(&(body.inertia * body.spins[i]), ir + i);
                if let Some((c, _)) = body.gyro.get(i) {
                    hdot = hdot.plus_scalar_unknown(c, ir + i);
                }
            }
            let inertial_force = acc.scaled(m);
            let weight = Lin::constant(m * g * gamma, dim); // minus the gravity force
            force = force.plus(&inertial_force);
            moment = moment
                .plus(&inertial_force.plus(&weight).times(&hat(&x)))
                .plus(&hdot);
            // Kane: Σ νᵢ·(m a + m g Γ) + βᵢ·Ḣ (+ the gyrostat's cᵢ·ω̇ + dᵢ r̈ᵢ) = uᵢ.
            let fk = inertial_force.plus(&weight);
            for i in 0..n {
                let (nu, beta) = (body.rails[i], body.spins[i]);
                for col in 0..dim {
                    let mut v = 0.0;
                    for row in 0..3 {
                        v += nu[row] * fk.c[(row, col)] + beta[row] * hdot.c[(row, col)];
                    }
                    shape_c[(i, col)] += v;
                }
                shape_k[i] += nu.dot(&fk.k) + beta.dot(&hdot.k);
                if let Some((c, d)) = body.gyro.get(i) {
                    for row in 0..3 {
                        shape_c[(i, iw + row)] += c[row];
                    }
                    shape_c[(i, ir + i)] += d;
                }
            }
        }
        // Rolling: V̇ − a ω̇ × Γ − a ω × (Γ × ω) = 0.
        let constraint = v_dot
            .plus(&omega_dot.times(&hat(&gamma)).scaled(a))
            .plus(&Lin::constant(-a * omega.cross(&gamma.cross(omega)), dim));

        let mut am = DMatrix::<f64>::zeros(dim, dim);
        let mut b0 = DVector::<f64>::zeros(dim);
        let mut bm = DMatrix::<f64>::zeros(dim, n);
        let put = |am: &mut DMatrix<f64>, b0: &mut DVector<f64>, row0: usize, l: &Lin| {
            for r in 0..3 {
                for c in 0..dim {
                    am[(row0 + r, c)] = l.c[(r, c)];
                }
                b0[row0 + r] = -l.k[r];
            }
        };
        put(&mut am, &mut b0, 0, &force);
        put(&mut am, &mut b0, 3, &moment);
        for i in 0..n {
            for c in 0..dim {
                am[(6 + i, c)] = shape_c[(i, c)];
            }
            b0[6 + i] = -shape_k[i];
            bm[(6 + i, i)] = 1.0;
        }
        put(&mut am, &mut b0, 6 + n, &constraint);
        Assembled { a: am, b0, b: bm }
    }

    /// Unpack a solution vector z.
    pub fn unpack(&self, z: &DVector<f64>) -> Response {
        let n = self.n;
        Response {
            omega_dot: V::new(z[0], z[1], z[2]),
            r_ddot: (0..n).map(|i| z[3 + i]).collect(),
            v_dot: V::new(z[3 + n], z[4 + n], z[5 + n]),
            contact_force: V::new(z[6 + n], z[7 + n], z[8 + n]),
        }
    }

    /// The accelerations under the inputs u, together with the drift part
    /// (u = 0) and the response to each unit input (linear part only).
    pub fn solve(
        &self,
        rot: &M3,
        omega: &V,
        r: &[f64],
        rdot: &[f64],
        u: &[f64],
    ) -> (Response, Response, Vec<Response>) {
        let sys = self.assemble(rot, omega, r, rdot);
        let lu = sys.a.clone().full_piv_lu();
        let solve = |rhs: &DVector<f64>| -> DVector<f64> {
            lu.solve(rhs).expect("the Newton–Euler system is singular")
        };
        let uv = DVector::from_column_slice(u);
        let full = self.unpack(&solve(&(&sys.b0 + &sys.b * uv)));
        let drift = self.unpack(&solve(&sys.b0));
        let cols = (0..self.n)
            .map(|j| self.unpack(&solve(&sys.b.column(j).into_owned())))
            .collect();
        (full, drift, cols)
    }

    /// Kinetic energy (sum over bodies, V = a ω × Γ) and potential energy
    /// m_T g (ρ_c·Γ) relative to C (C stays at height a).
    pub fn energy(&self, rot: &M3, omega: &V, r: &[f64], rdot: &[f64]) -> (f64, f64) {
        let gamma: V = rot.transpose() * V::z();
        let vel_c = self.radius * omega.cross(&gamma);
        let mut t = 0.0;
        for body in &self.bodies {
            let x = self.position(body, r);
            let mut xdot = V::zeros();
            let mut spin = *omega;
            for (i, &rd) in rdot.iter().enumerate().take(self.n) {
                xdot += rd * body.rails[i];
                spin += rd * body.spins[i];
                if let Some((c, d)) = body.gyro.get(i) {
                    t += rd * c.dot(omega) + 0.5 * d * rd * rd;
                }
            }
            let v = vel_c + omega.cross(&x) + xdot;
            t += 0.5 * body.mass * v.norm_squared() + 0.5 * spin.dot(&(body.inertia * spin));
        }
        (
            t,
            self.total_mass() * self.gravity * self.com(r).dot(&gamma),
        )
    }
}
