//! The reduced Chaplygin sphere/top model (design note chaplygin.md §1–§3)
//! against an independent Newton–Euler formulation with the rolling
//! constraint enforced by a contact-force multiplier (`common_chaplygin`), its
//! invariants along simulated trajectories (energy, energy balance, the
//! sphere's spatial momentum, the top's Γ·K law, orthogonality of R), and the
//! honesty of `depends_on` against forward-mode AD.
//!
//! Run with `--nocapture` to see the measured discrepancies.

mod common_chaplygin;

use common_chaplygin::{Body, M3, Multibody, V, hat, parallel_axis, rotation, rotation_rate};
use nonholonomic::sim::{IntegratorOptions, Trajectory, simulate_law};
use nonholonomic::system::{ControlAffine, Scalar};
use nonholonomic_models::chaplygin::{
    Actuators, ChaplyginParams, ChaplyginRobot, OMEGA, POS, QUAT, SHAPE, rotation as rot,
};
use num_dual::Dual64;

// ---------------------------------------------------------------------------
// Random numbers (SplitMix64; no dependency, reproducible).

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn vec3(&mut self, s: f64) -> V {
        V::new(
            self.uniform(-s, s),
            self.uniform(-s, s),
            self.uniform(-s, s),
        )
    }
    fn unit3(&mut self) -> V {
        loop {
            let v = self.vec3(1.0);
            let l = v.norm();
            if l > 0.1 && l <= 1.0 {
                return v / l;
            }
        }
    }
    fn quaternion(&mut self) -> [f64; 4] {
        loop {
            let q = [
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
            ];
            let l = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            if l > 0.1 && l <= 1.0 {
                return q.map(|v| v / l);
            }
        }
    }
    /// A random symmetric positive definite matrix with eigenvalues in [lo, hi].
    fn spd(&mut self, lo: f64, hi: f64) -> M3 {
        let q = rotation(&self.quaternion());
        let d = M3::from_diagonal(&V::new(
            self.uniform(lo, hi),
            self.uniform(lo, hi),
            self.uniform(lo, hi),
        ));
        let m = q * d * q.transpose();
        (m + m.transpose()) * 0.5
    }
}

fn arr(v: &V) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

fn mat_arr(m: &M3) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    inf_norm(&d) / inf_norm(b).max(1e-300)
}

// ---------------------------------------------------------------------------
// Test systems: the model's parameters and the independent multibody.

/// The multibody of a rotor parameter set read as a gyrostat: one carrier
/// (the base with the rotors locked: mass m_T, centre of mass ρ_c, inertia
/// J − m_T (|ρ_c|² I − ρ_c ρ_cᵀ) about ρ_c) carrying abstract rotors with
/// kinetic energy ω·Σ ṙᵢ cᵢ + ½ Σ dᵢ ṙᵢ² (cᵢ = M₁₂ column i, dᵢ = M₂₂ᵢᵢ).
fn gyrostat(p: &ChaplyginParams) -> Multibody {
    let Actuators::Rotors { columns, inertias } = &p.actuators else {
        panic!("rotors expected");
    };
    let n = columns.len();
    let com = V::from(p.com);
    let j = M3::from_fn(|r, c| p.inertia[r][c]);
    let mut carrier = Body::fixed(p.mass, com, j - p.mass * parallel_axis(&com), n);
    carrier.gyro = columns
        .iter()
        .zip(inertias)
        .map(|(c, d)| (V::from(*c), *d))
        .collect();
    Multibody {
        radius: p.radius,
        gravity: p.gravity,
        n,
        bodies: vec![carrier],
    }
}

/// A random physical rotor top: a base rigid body plus n axisymmetric rigid
/// rotors (mass, centre, axis bᵢ, axial inertia Jᵢ, transverse inertia), all
/// Newton–Euler bodies; the model's parameters are derived from them
/// (J = locked inertia about C, M₁₂ = [Jᵢ bᵢ], M₂₂ = diag Jᵢ).
fn random_rigid_rotor_top(rng: &mut Rng, n: usize, gravity: f64) -> (ChaplyginParams, Multibody) {
    let radius = rng.uniform(0.6, 1.5);
    let base_mass = rng.uniform(1.0, 3.0);
    let mut bodies = vec![Body::fixed(
        base_mass,
        rng.vec3(0.25 * radius),
        rng.spd(0.5, 2.0),
        n,
    )];
    let (mut columns, mut inertias) = (Vec::new(), Vec::new());
    for i in 0..n {
        let b = rng.unit3();
        let (ja, jt) = (rng.uniform(0.05, 0.4), rng.uniform(0.02, 0.3));
        let inertia = M3::identity() * jt + (ja - jt) * b * b.transpose();
        let mut rotor = Body::fixed(rng.uniform(0.05, 0.4), rng.vec3(0.5 * radius), inertia, n);
        rotor.spins[i] = b;
        bodies.push(rotor);
        columns.push(arr(&(ja * b)));
        inertias.push(ja);
    }
    let mb = Multibody {
        radius,
        gravity,
        n,
        bodies,
    };
    let params = ChaplyginParams {
        radius,
        mass: mb.total_mass(),
        inertia: mat_arr(&mb.locked_inertia(&vec![0.0; n])),
        com: arr(&mb.com(&vec![0.0; n])),
        gravity,
        actuators: Actuators::Rotors { columns, inertias },
    };
    (params, mb)
}

/// A random rotor top in the model's parametrisation directly (random SPD J,
/// random M₁₂ and M₂₂, random ρ_c), redrawn until the constructor accepts it.
fn random_gyrostat_top(rng: &mut Rng, n: usize) -> ChaplyginParams {
    loop {
        let radius = rng.uniform(0.6, 1.5);
        let p = ChaplyginParams {
            radius,
            mass: rng.uniform(1.0, 3.0),
            inertia: mat_arr(&rng.spd(1.0, 4.0)),
            com: arr(&rng.vec3(0.3 * radius)),
            gravity: rng.uniform(0.5, 10.0),
            actuators: Actuators::Rotors {
                columns: (0..n).map(|_| arr(&rng.vec3(0.6))).collect(),
                inertias: (0..n).map(|_| rng.uniform(0.3, 1.5)).collect(),
            },
        };
        if ChaplyginRobot::new(p.clone()).is_ok() {
            return p;
        }
    }
}

/// Random sliders: a base rigid body plus n point masses on rails
/// ρᵢ(r) = ρᵢ₀ + rᵢ νᵢ; the model's parameters are derived from them (J
/// and ρ_c at r = 0, m_T including the sliders). The axes are handed to the
/// model unnormalised (it normalises them).
fn random_sliders(rng: &mut Rng, n: usize, gravity: f64) -> (ChaplyginParams, Multibody) {
    let radius = rng.uniform(0.6, 1.5);
    let mut bodies = vec![Body::fixed(
        rng.uniform(1.0, 3.0),
        rng.vec3(0.25 * radius),
        rng.spd(0.5, 2.0),
        n,
    )];
    let (mut axes, mut offsets, mut masses) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let nu = rng.unit3();
        let mass = rng.uniform(0.05, 0.5);
        let offset = rng.vec3(0.5 * radius);
        let mut slider = Body::fixed(mass, offset, M3::zeros(), n);
        slider.rails[i] = nu;
        bodies.push(slider);
        axes.push(arr(&(rng.uniform(0.3, 3.0) * nu)));
        offsets.push(arr(&offset));
        masses.push(mass);
    }
    let mb = Multibody {
        radius,
        gravity,
        n,
        bodies,
    };
    let params = ChaplyginParams {
        radius,
        mass: mb.total_mass(),
        inertia: mat_arr(&mb.locked_inertia(&vec![0.0; n])),
        com: arr(&mb.com(&vec![0.0; n])),
        gravity,
        actuators: Actuators::Sliders {
            axes,
            offsets,
            masses,
        },
    };
    (params, mb)
}

fn robot(p: &ChaplyginParams) -> ChaplyginRobot {
    ChaplyginRobot::new(p.clone()).expect("valid parameters")
}

/// A random state: attitude, contact position, ω, r (within ±`shape`), ṙ.
fn random_state(robot: &ChaplyginRobot, rng: &mut Rng, speed: f64, shape: f64) -> Vec<f64> {
    let n = robot.actuators();
    let mut q = vec![0.0; robot.nx()];
    q[QUAT..QUAT + 4].copy_from_slice(&rng.quaternion());
    q[POS] = rng.uniform(-3.0, 3.0);
    q[POS + 1] = rng.uniform(-3.0, 3.0);
    for k in 0..3 {
        q[OMEGA + k] = rng.uniform(-speed, speed);
    }
    for i in 0..n {
        q[SHAPE + i] = rng.uniform(-shape, shape);
        q[SHAPE + n + i] = rng.uniform(-speed, speed);
    }
    q
}

// ---------------------------------------------------------------------------
// 1. Reduced equations == Newton–Euler + contact multiplier.

#[derive(Debug, Default)]
struct Discrepancy {
    /// (ω̇, r̈) of f + G u.
    total: f64,
    /// (ω̇, r̈) of f.
    drift: f64,
    /// (ω̇, r̈) of each column of G.
    inputs: f64,
    /// ẋ.
    xdot: f64,
    /// Ṙ = R ω̂ from the quaternion rows.
    attitude: f64,
    /// The model's energy against the multibody's.
    energy: f64,
}

impl Discrepancy {
    fn max(&mut self, o: &Discrepancy) {
        self.total = self.total.max(o.total);
        self.drift = self.drift.max(o.drift);
        self.inputs = self.inputs.max(o.inputs);
        self.xdot = self.xdot.max(o.xdot);
        self.attitude = self.attitude.max(o.attitude);
        self.energy = self.energy.max(o.energy);
    }
    fn worst(&self) -> f64 {
        [
            self.total,
            self.drift,
            self.inputs,
            self.xdot,
            self.attitude,
            self.energy,
        ]
        .into_iter()
        .fold(0.0, f64::max)
    }
}

/// Compare the model with the multibody at `states` random states.
fn compare(
    label: &str,
    robot: &ChaplyginRobot,
    mb: &Multibody,
    rng: &mut Rng,
    states: usize,
    shape: f64,
) -> Discrepancy {
    let (nx, n) = (robot.nx(), robot.actuators());
    assert_eq!(mb.n, n);
    let mut worst = Discrepancy::default();
    for _ in 0..states {
        let q = random_state(robot, rng, 2.0, shape);
        let u: Vec<f64> = (0..n).map(|_| rng.uniform(-3.0, 3.0)).collect();
        let (mut f, mut g) = (vec![0.0; nx], vec![0.0; nx * n]);
        robot.fields(&q, &mut f, &mut g);
        let qdot: Vec<f64> = (0..nx)
            .map(|i| f[i] + (0..n).map(|j| g[i * n + j] * u[j]).sum::<f64>())
            .collect();
        let rm = rotation(&q[QUAT..QUAT + 4]);
        let omega = V::new(q[OMEGA], q[OMEGA + 1], q[OMEGA + 2]);
        let (r, rdot) = (&q[SHAPE..SHAPE + n], &q[SHAPE + n..SHAPE + 2 * n]);
        let (full, drift, cols) = mb.solve(&rm, &omega, r, rdot, &u);
        // Pick the (ω̇, r̈) rows of a model vector.
        let accel_rows = |v: &dyn Fn(usize) -> f64| -> Vec<f64> {
            (0..3)
                .map(|k| v(OMEGA + k))
                .chain((0..n).map(|i| v(SHAPE + n + i)))
                .collect()
        };
        let ind = |resp: &common_chaplygin::Response| -> Vec<f64> {
            resp.omega_dot
                .iter()
                .copied()
                .chain(resp.r_ddot.iter().copied())
                .collect()
        };
        let mut d = Discrepancy {
            total: rel_diff(&accel_rows(&|i| qdot[i]), &ind(&full)),
            drift: rel_diff(&accel_rows(&|i| f[i]), &ind(&drift)),
            ..Default::default()
        };
        for (j, col) in cols.iter().enumerate() {
            d.inputs = d
                .inputs
                .max(rel_diff(&accel_rows(&|i| g[i * n + j]), &ind(col)));
        }
        // Rolling: the spatial velocity of C is R V, V = a ω × Γ.
        let gamma: V = rm.transpose() * V::z();
        let cdot = rm * (mb.radius * omega.cross(&gamma));
        d.xdot = rel_diff(&qdot[POS..POS + 2], &[cdot[0], cdot[1]]);
        // Kinematics: Ṙ = R ω̂, ṙ = ṙ, and no input enters them.
        let rdot_m = rotation_rate(&q[QUAT..QUAT + 4], &qdot[QUAT..QUAT + 4]);
        d.attitude = (rdot_m - rm * hat(&omega)).abs().max() / omega.norm();
        assert_eq!(&qdot[SHAPE..SHAPE + n], rdot, "{label}: ṙ rows");
        for row in (QUAT..OMEGA).chain(SHAPE..SHAPE + n) {
            for j in 0..n {
                assert_eq!(g[row * n + j], 0.0, "{label}: G row {row} col {j}");
            }
        }
        let (kin, pot) = mb.energy(&rm, &omega, r, rdot);
        d.energy = (robot.energy(&q) - kin - pot).abs() / (kin + pot.abs());
        // The contact force holds the weight on average; at least it is finite.
        assert!(full.contact_force.iter().all(|v| v.is_finite()));
        assert!(full.v_dot.iter().all(|v| v.is_finite()));
        worst.max(&d);
    }
    println!(
        "{label}: max rel. discrepancy (ω̇, r̈) of f+Gu {:.2e}, of f {:.2e}, of G {:.2e}; \
         ẋ {:.2e}; Ṙ−Rω̂ {:.2e}; energy {:.2e}",
        worst.total, worst.drift, worst.inputs, worst.xdot, worst.attitude, worst.energy
    );
    worst
}

const TOL: f64 = 1e-12;

#[test]
fn paper_sphere_and_top_match_newton_euler() {
    let mut rng = Rng(1);
    let mut all = Discrepancy::default();
    let mut top_low_g = ChaplyginParams::paper_top();
    top_low_g.gravity = 0.5;
    for (label, p) in [
        ("paper sphere", ChaplyginParams::paper_sphere()),
        ("paper top g=9.81", ChaplyginParams::paper_top()),
        ("paper top g=0.5", top_low_g),
    ] {
        let d = compare(label, &robot(&p), &gyrostat(&p), &mut rng, 200, 2.0);
        all.max(&d);
    }
    assert!(all.worst() <= TOL, "{all:?}");
}

#[test]
fn random_rotor_tops_match_newton_euler() {
    let mut rng = Rng(2);
    let mut all = Discrepancy::default();
    for case in 0..12 {
        let n = 1 + case % 3;
        // Physical rotors: base + axisymmetric rigid rotors, each its own body.
        let (p, mb) = random_rigid_rotor_top(&mut rng, n, 9.81);
        let d = compare(
            &format!("rigid rotors #{case} (n={n})"),
            &robot(&p),
            &mb,
            &mut rng,
            50,
            3.0,
        );
        all.max(&d);
        // The same parameters read as a gyrostat (one carrier body).
        let d = compare(
            &format!("rigid rotors #{case} as gyrostat"),
            &robot(&p),
            &gyrostat(&p),
            &mut rng,
            20,
            3.0,
        );
        all.max(&d);
        // Random J, M₁₂, M₂₂, ρ_c in the model's parametrisation.
        let p = random_gyrostat_top(&mut rng, n);
        let d = compare(
            &format!("random gyrostat top #{case} (n={n})"),
            &robot(&p),
            &gyrostat(&p),
            &mut rng,
            50,
            3.0,
        );
        all.max(&d);
    }
    println!("rotor tops: worst {:.2e}", all.worst());
    assert!(all.worst() <= TOL, "{all:?}");
}

#[test]
fn random_sliders_match_newton_euler() {
    let mut rng = Rng(3);
    let mut all = Discrepancy::default();
    for case in 0..15 {
        let n = 1 + case % 3;
        let g = if case % 5 == 4 { 0.0 } else { 9.81 };
        let (p, mb) = random_sliders(&mut rng, n, g);
        let d = compare(
            &format!("sliders #{case} (n={n}, g={g})"),
            &robot(&p),
            &mb,
            &mut rng,
            50,
            0.4,
        );
        all.max(&d);
    }
    println!("sliders: worst {:.2e}", all.worst());
    assert!(all.worst() <= TOL, "{all:?}");
}

#[test]
fn shape_inputs_are_torques_times_delta() {
    let mut rng = Rng(4);
    let (sl, _) = random_sliders(&mut rng, 2, 9.81);
    let mut worst = 0.0f64;
    for p in [
        ChaplyginParams::paper_sphere(),
        ChaplyginParams::paper_top(),
        random_gyrostat_top(&mut rng, 3),
        sl,
    ] {
        let torque = robot(&p);
        let shaped = torque.with_shape_inputs();
        let (nx, n) = (torque.nx(), torque.actuators());
        for _ in 0..20 {
            let q = random_state(&torque, &mut rng, 2.0, 0.4);
            let (mut f, mut g) = (vec![0.0; nx], vec![0.0; nx * n]);
            let (mut fs, mut gs) = (vec![0.0; nx], vec![0.0; nx * n]);
            torque.fields(&q, &mut f, &mut g);
            shaped.fields(&q, &mut fs, &mut gs);
            worst = worst.max(rel_diff(&fs, &f));
            let gamma = torque.gamma(&q);
            let (a, delta) = torque.connection(&gamma, &q[SHAPE..SHAPE + n]);
            let gd: Vec<f64> = (0..nx * n)
                .map(|e| {
                    let (row, i) = (e / n, e % n);
                    (0..n).map(|k| g[row * n + k] * delta[k * n + i]).sum()
                })
                .collect();
            worst = worst.max(rel_diff(&gs, &gd));
            for i in 0..n {
                for r in 0..3 {
                    worst = worst.max((gs[(OMEGA + r) * n + i] + a[i][r]).abs());
                }
            }
        }
    }
    println!("shape inputs: max rel. |G_ũ − G Δ| {worst:.2e}");
    assert!(worst <= 1e-12, "{worst:e}");
}

// ---------------------------------------------------------------------------
// 2. Invariants along trajectories.

/// The model with two integrals appended to the state: the work W with
/// Ẇ = ṙ·u (control-affine: G row = ṙ), and H with Ḣ = −m_T a (ω·(Γ×ρ_c))(ω·Γ)
/// (the top's law for h = Γ·K, ρ_c the parameter at r = 0).
struct WithIntegrals<'a> {
    robot: &'a ChaplyginRobot,
}

impl ControlAffine for WithIntegrals<'_> {
    fn nx(&self) -> usize {
        self.robot.nx() + 2
    }
    fn nu(&self) -> usize {
        self.robot.nu()
    }
    fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
        let (nx, m) = (self.robot.nx(), self.robot.nu());
        self.robot.fields(&q[..nx], &mut f[..nx], &mut g[..nx * m]);
        let rate = self.robot.rate_offset();
        for j in 0..m {
            g[nx * m + j] = q[rate + j];
            g[(nx + 1) * m + j] = S::from(0.0);
        }
        f[nx] = S::from(0.0);
        // Γ = third row of R(q/|q|).
        let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
        let s = S::from(2.0) / (w * w + x * x + y * y + z * z);
        let gamma = [
            s * (x * z - w * y),
            s * (y * z + w * x),
            S::from(1.0) - s * (x * x + y * y),
        ];
        let omega = [q[OMEGA], q[OMEGA + 1], q[OMEGA + 2]];
        let p = self.robot.params();
        let rc = p.com.map(S::from);
        let gxr = [
            gamma[1] * rc[2] - gamma[2] * rc[1],
            gamma[2] * rc[0] - gamma[0] * rc[2],
            gamma[0] * rc[1] - gamma[1] * rc[0],
        ];
        let dot = |u: &[S; 3], v: &[S; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        f[nx + 1] = -S::from(p.mass * p.radius) * dot(&omega, &gxr) * dot(&omega, &gamma);
    }
}

fn opts() -> IntegratorOptions {
    IntegratorOptions {
        rtol: 1e-13,
        atol: 1e-13,
        max_steps: 200_000,
    }
}

/// Simulate the model (with the appended integrals W, H = 0 at t = 0) under a
/// law u(t, q).
fn run(
    robot: &ChaplyginRobot,
    q0: &[f64],
    t_end: f64,
    samples: usize,
    law: impl Fn(f64, &[f64], &mut [f64]),
) -> Trajectory {
    let sys = WithIntegrals { robot };
    let mut y0 = q0.to_vec();
    y0.extend([0.0, 0.0]);
    simulate_law(&sys, &y0, t_end, law, &[], samples, &opts()).expect("simulation")
}

/// ‖RᵀR − I‖ and ||q| − 1| along a trajectory.
fn attitude_defects(robot: &ChaplyginRobot, tr: &Trajectory) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for q in &tr.q {
        let d = rot::orthogonality_defect(&robot.attitude(&q[..robot.nx()]));
        let nq = q[..4].iter().map(|v| v * v).sum::<f64>().sqrt();
        worst = (worst.0.max(d), worst.1.max((nq - 1.0).abs()));
    }
    worst
}

/// A moving start state (r = 0 for sliders so that they start centred).
fn moving_state(robot: &ChaplyginRobot, rng: &mut Rng, speed: f64) -> Vec<f64> {
    let mut q = random_state(robot, rng, speed, 0.0);
    for v in &mut q[SHAPE + robot.actuators()..] {
        *v *= 0.3;
    }
    q
}

fn smooth_torque(n: usize, amp: f64) -> impl Fn(f64, &[f64], &mut [f64]) {
    move |t, _q, u| {
        for (j, uj) in u.iter_mut().enumerate().take(n) {
            let k = j as f64;
            *uj = amp * ((0.7 + 0.3 * k) * t + 0.4 * k).sin() + 0.3 * amp * (1.9 * t - k).cos();
        }
    }
}

/// The systems of the energy tests, with the stiffness k of a spring law
/// u = −k r that holds the sliders near r = 0 (0: no spring).
fn test_systems(rng: &mut Rng) -> Vec<(&'static str, ChaplyginRobot, f64)> {
    let mut top = ChaplyginParams::paper_top();
    top.gravity = 9.81;
    let (sl, _) = random_sliders(rng, 3, 9.81);
    let (rt, _) = random_rigid_rotor_top(rng, 3, 9.81);
    vec![
        ("paper sphere", robot(&ChaplyginParams::paper_sphere()), 0.0),
        ("paper top g=9.81", robot(&top), 0.0),
        ("random rotor top", robot(&rt), 0.0),
        // Free sliders fall along their rails under gravity (r grows like
        // g t²/2): a valid but extreme test; the spring keeps them in range.
        ("random sliders, free", robot(&sl), 0.0),
        ("random sliders, spring u = −k r", robot(&sl), 40.0),
    ]
}

/// The energy scale T + |U| of a state (T = ½ ξᵀ M ξ from the mass matrix,
/// U = E − T).
fn energy_scale(robot: &ChaplyginRobot, q: &[f64]) -> f64 {
    let n = robot.actuators();
    let xi: Vec<f64> = q[OMEGA..OMEGA + 3]
        .iter()
        .chain(&q[SHAPE + n..SHAPE + 2 * n])
        .copied()
        .collect();
    let m = robot.mass_matrix(&robot.gamma(q), &q[SHAPE..SHAPE + n]);
    let d = 3 + n;
    let t: f64 = 0.5
        * (0..d)
            .map(|r| (0..d).map(|c| xi[r] * m[r * d + c] * xi[c]).sum::<f64>())
            .sum::<f64>();
    t + (robot.energy(q) - t).abs()
}

fn max_shape(robot: &ChaplyginRobot, tr: &Trajectory) -> f64 {
    tr.q.iter()
        .map(|q| inf_norm(&q[SHAPE..SHAPE + robot.actuators()]))
        .fold(0.0, f64::max)
}

#[test]
fn energy_is_conserved_without_torque() {
    let mut rng = Rng(5);
    for (label, robot, k) in test_systems(&mut rng) {
        let n = robot.actuators();
        let q0 = moving_state(&robot, &mut rng, 1.0);
        // With the spring, E + ½ k |r|² is the conserved energy.
        let total = |q: &[f64]| {
            robot.energy(q) + 0.5 * k * q[SHAPE..SHAPE + n].iter().map(|r| r * r).sum::<f64>()
        };
        let law = move |_t: f64, q: &[f64], u: &mut [f64]| {
            for (i, ui) in u.iter_mut().enumerate() {
                *ui = -k * q[SHAPE + i];
            }
        };
        let tr = run(&robot, &q0, 10.0, 400, law);
        let nx = robot.nx();
        let (e0, scale) = (total(&q0), energy_scale(&robot, &q0));
        let drift =
            tr.q.iter()
                .map(|q| (total(&q[..nx]) - e0).abs())
                .fold(0.0, f64::max)
                / scale;
        let (orth, norm) = attitude_defects(&robot, &tr);
        println!(
            "{label}: E(0) = {e0:.4} (T + |U| = {scale:.4}), max |E(t) − E(0)|/(T + |U|) over \
             t ≤ 10: {drift:.2e}; ‖RᵀR − I‖ {orth:.1e}, ||q| − 1| {norm:.1e}, max |r| {:.2}",
            max_shape(&robot, &tr)
        );
        assert!(drift <= 1e-10, "{label}: energy drift {drift:e}");
        assert!(orth <= 1e-12, "{label}: orthogonality {orth:e}");
        if k > 0.0 {
            assert!(max_shape(&robot, &tr) < 2.0, "{label}: the spring holds r");
        }
    }
}

#[test]
fn energy_balance_with_torque() {
    let mut rng = Rng(6);
    for (label, robot, k) in test_systems(&mut rng) {
        let n = robot.actuators();
        let q0 = moving_state(&robot, &mut rng, 0.5);
        let amp = if robot.has_rotors() { 1.0 } else { 2.0 };
        let torque = smooth_torque(n, amp);
        // The work integral uses the applied u (spring included).
        let law = move |t: f64, q: &[f64], u: &mut [f64]| {
            torque(t, q, u);
            for (i, ui) in u.iter_mut().enumerate() {
                *ui -= k * q[SHAPE + i];
            }
        };
        let tr = run(&robot, &q0, 10.0, 400, law);
        let nx = robot.nx();
        let e0 = robot.energy(&q0);
        let mut worst = 0.0f64;
        let mut scale = energy_scale(&robot, &q0);
        for q in &tr.q {
            scale = scale.max(energy_scale(&robot, &q[..nx]));
            worst = worst.max((robot.energy(&q[..nx]) - e0 - q[nx]).abs());
        }
        let last = tr.final_state();
        let (orth, _) = attitude_defects(&robot, &tr);
        println!(
            "{label}: E(0) = {e0:.4}, E(T) − E(0) = {:.6}, ∫ṙ·u = {:.6}, \
             max |E(t) − E(0) − ∫₀ᵗ ṙ·u| / max(T + |U|) = {:.2e}; ‖RᵀR − I‖ {orth:.1e}, max |r| {:.2}",
            robot.energy(&last[..nx]) - e0,
            last[nx],
            worst / scale,
            max_shape(&robot, &tr)
        );
        assert!(
            (robot.energy(&last[..nx]) - e0).abs() > 1e-3 * scale,
            "{label}: the torque should change the energy"
        );
        assert!(
            worst <= 1e-9 * scale,
            "{label}: balance {:e}",
            worst / scale
        );
        assert!(orth <= 1e-12);
    }
}

#[test]
fn sphere_spatial_momentum_is_conserved_and_from_rest_omega_is_minus_a_rdot() {
    let robot = robot(&ChaplyginParams::paper_sphere());
    let (nx, n) = (robot.nx(), robot.actuators());
    let mut rng = Rng(7);
    let spatial = |q: &[f64]| -> V {
        let r = M3::from_fn(|i, j| robot.attitude(q)[i][j]);
        r * V::from(robot.momentum(q))
    };
    // From a moving state under torques: R K is constant.
    let q0 = moving_state(&robot, &mut rng, 1.0);
    let tr = run(&robot, &q0, 10.0, 400, smooth_torque(n, 2.0));
    let k0 = spatial(&q0);
    let drift =
        tr.q.iter()
            .map(|q| (spatial(&q[..nx]) - k0).norm())
            .fold(0.0, f64::max)
            / k0.norm();
    // K alone is not constant (the torques do move the ball).
    let body_change =
        tr.q.iter()
            .map(|q| (V::from(robot.momentum(&q[..nx])) - V::from(robot.momentum(&q0))).norm())
            .fold(0.0, f64::max)
            / k0.norm();
    println!(
        "sphere: max ‖RK(t) − RK(0)‖/‖RK(0)‖ = {drift:.2e} (body K varies by {body_change:.2})"
    );
    assert!(drift <= 1e-10, "R K drift {drift:e}");
    assert!(body_change > 1e-2);
    // From rest: K ≡ 0, so ω = −A(Γ) ṙ.
    let rest = robot.rest_state(&[0.3, -0.2, 0.5], &[0.1, 0.2]);
    let tr = run(&robot, &rest, 10.0, 400, smooth_torque(n, 2.0));
    let mut worst = 0.0f64;
    let mut omega_max = 0.0f64;
    for q in &tr.q {
        let (a, _) = robot.connection(&robot.gamma(&q[..nx]), &q[SHAPE..SHAPE + n]);
        let mut res = V::new(q[OMEGA], q[OMEGA + 1], q[OMEGA + 2]);
        omega_max = omega_max.max(res.norm());
        for (i, ai) in a.iter().enumerate() {
            res += q[SHAPE + n + i] * V::from(*ai);
        }
        worst = worst.max(res.norm());
    }
    println!("sphere from rest: max ‖ω + A(Γ) ṙ‖ = {worst:.2e} (max ‖ω‖ = {omega_max:.3})");
    assert!(omega_max > 0.1);
    assert!(worst <= 1e-12 * omega_max.max(1.0), "{worst:e}");
    let (orth, _) = attitude_defects(&robot, &tr);
    assert!(orth <= 1e-12);
}

#[test]
fn top_vertical_momentum_obeys_its_law() {
    let mut rng = Rng(8);
    let (rt, _) = random_rigid_rotor_top(&mut rng, 3, 9.81);
    let mut paper = ChaplyginParams::paper_top();
    paper.gravity = 9.81;
    for (label, p) in [("paper top", paper), ("random rotor top", rt)] {
        let robot = robot(&p);
        let (nx, n) = (robot.nx(), robot.actuators());
        let h = |q: &[f64]| V::from(robot.gamma(q)).dot(&V::from(robot.momentum(q)));
        for torque in [0.0, 1.5] {
            let q0 = moving_state(&robot, &mut rng, 1.5);
            let tr = run(&robot, &q0, 10.0, 400, smooth_torque(n, torque));
            let h0 = h(&q0);
            let scale = V::from(robot.momentum(&q0)).norm();
            let mut worst = 0.0f64;
            let mut change = 0.0f64;
            for q in &tr.q {
                let dh = h(&q[..nx]) - h0;
                change = change.max(dh.abs());
                worst = worst.max((dh - q[nx + 1]).abs());
            }
            println!(
                "{label}, torque amplitude {torque}: max |h(t) − h(0) − ∫ḣ| / ‖K(0)‖ = {:.2e} \
                 (h varies by {:.3e})",
                worst / scale,
                change / scale
            );
            assert!(change > 1e-4 * scale, "{label}: h should vary for a top");
            assert!(worst <= 1e-10 * scale, "{label}: {:e}", worst / scale);
        }
    }
}

// ---------------------------------------------------------------------------
// 3. depends_on against forward-mode AD.

#[test]
fn depends_on_is_honest() {
    let mut rng = Rng(9);
    let (sl, _) = random_sliders(&mut rng, 3, 9.81);
    let (rt, _) = random_rigid_rotor_top(&mut rng, 2, 9.81);
    let base = [
        robot(&ChaplyginParams::paper_sphere()),
        robot(&ChaplyginParams::paper_top()),
        robot(&rt),
        robot(&sl),
    ];
    let mut checked = 0;
    for robot in base.iter().flat_map(|r| [r.clone(), r.with_shape_inputs()]) {
        let (nx, n) = (robot.nx(), robot.nu());
        let independent: Vec<usize> = (0..nx).filter(|&i| !robot.depends_on(i)).collect();
        // x is never read; rotor angles are not either; slider positions are.
        assert!(independent.contains(&POS) && independent.contains(&(POS + 1)));
        for _ in 0..10 {
            let q = random_state(&robot, &mut rng, 2.0, 0.4);
            for &k in &independent {
                let qd: Vec<Dual64> = (0..nx)
                    .map(|i| Dual64::new(q[i], if i == k { 1.0 } else { 0.0 }))
                    .collect();
                let (mut f, mut g) = (vec![Dual64::from(0.0); nx], vec![Dual64::from(0.0); nx * n]);
                robot.fields(&qd, &mut f, &mut g);
                for (i, v) in f.iter().chain(&g).enumerate() {
                    assert!(v.re.is_finite());
                    assert_eq!(v.eps, 0.0, "entry {i} depends on q{k} ({})", v.eps);
                }
                checked += 1;
            }
            // The converse is not a requirement, but the declared dependence
            // on ω must be real (a sanity check of the seeding).
            let qd: Vec<Dual64> = (0..nx)
                .map(|i| Dual64::new(q[i], if i == OMEGA { 1.0 } else { 0.0 }))
                .collect();
            let (mut f, mut g) = (vec![Dual64::from(0.0); nx], vec![Dual64::from(0.0); nx * n]);
            robot.fields(&qd, &mut f, &mut g);
            assert!(f.iter().any(|v| v.eps != 0.0));
        }
        if robot.has_rotors() {
            assert_eq!(independent.len(), 2 + n);
        } else {
            assert_eq!(independent.len(), 2);
        }
    }
    println!("depends_on: {checked} (state, coordinate) pairs checked, all derivatives exactly 0");
}
