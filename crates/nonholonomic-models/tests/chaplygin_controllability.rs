//! Controllability of the Chaplygin sphere/top (seed 000, Sec. 5 and
//! Appendix 8; design note chaplygin.md §4 and §8): the symmetric products by
//! AD against the closed forms, the Appendix 8.2 determinant against its
//! corrected closed form, Lemma A.1 both ways, and the verdicts of Sec. 5.

use nalgebra::{DMatrix, DVector};
use nonholonomic::analysis::{Field, eval_field};
use nonholonomic_models::chaplygin::controllability::{
    ControllabilityError, ControllabilityOptions, ControllabilityReport, KinematicSystem,
    MechanicalSystem, SymField, Verdict, analyze, appendix_columns, appendix_determinant,
    fibre_components, fibre_determinant, min_singular_value, one_slider_top, products, random_unit,
    two_actuator_check, two_rotor_sphere, two_rotor_top, two_slider_top,
};
use nonholonomic_models::chaplygin::{Actuators, ChaplyginParams, ChaplyginRobot};
use num_dual::Dual;

const E3: [f64; 3] = [0.0, 0.0, 1.0];

fn robot(p: ChaplyginParams) -> ChaplyginRobot {
    ChaplyginRobot::new(p).expect("valid parameters")
}

fn opts() -> ControllabilityOptions {
    ControllabilityOptions::default()
}

fn report(p: ChaplyginParams, gamma: [f64; 3]) -> ControllabilityReport {
    analyze(&robot(p), gamma, &opts()).expect("analysis runs")
}

// --- small helpers --------------------------------------------------------

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn vec3(&mut self, lo: f64, hi: f64) -> [f64; 3] {
        [self.range(lo, hi), self.range(lo, hi), self.range(lo, hi)]
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    norm(&a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<_>>())
}

fn mass(robot: &ChaplyginRobot, gamma: &[f64; 3]) -> DMatrix<f64> {
    let n = robot.actuators();
    let d = 3 + n;
    DMatrix::from_row_slice(d, d, &robot.mass_matrix(gamma, &vec![0.0; n]))
}

/// M⁻¹[τ; 0].
fn minv_top(robot: &ChaplyginRobot, gamma: &[f64; 3], tau: &[f64; 3]) -> Vec<f64> {
    let m = mass(robot, gamma);
    let mut rhs = DVector::zeros(m.nrows());
    rhs.as_mut_slice()[..3].copy_from_slice(tau);
    m.lu()
        .solve(&rhs)
        .expect("M invertible")
        .as_slice()
        .to_vec()
}

/// Top block of M v.
fn m_top(robot: &ChaplyginRobot, gamma: &[f64; 3], v: &[f64]) -> Vec<f64> {
    let mv = mass(robot, gamma) * DVector::from_column_slice(v);
    mv.as_slice()[..3].to_vec()
}

fn connection(robot: &ChaplyginRobot, gamma: &[f64; 3]) -> (Vec<[f64; 3]>, DMatrix<f64>) {
    let n = robot.actuators();
    let (a, d) = robot.connection(gamma, &vec![0.0; n]);
    (a, DMatrix::from_row_slice(n, n, &d))
}

/// dΔ/dΓ · v (n × n) by forward-mode AD of `connection`.
fn d_delta(robot: &ChaplyginRobot, gamma: &[f64; 3], v: &[f64; 3]) -> DMatrix<f64> {
    let n = robot.actuators();
    let g: [Dual<f64>; 3] = std::array::from_fn(|k| Dual::new(gamma[k], v[k]));
    let (_, d) = robot.connection(&g, &vec![Dual::from(0.0); n]);
    DMatrix::from_row_slice(n, n, &d.iter().map(|x| x.eps).collect::<Vec<_>>())
}

/// The closed form of §4: ⟨Yᵢ:Yⱼ⟩ = [−A; I] DΔᵢⱼ, DΔᵢⱼ = Δ⁻¹[∂Δᵢ/∂Γ (Aⱼ × Γ) +
/// ∂Δⱼ/∂Γ (Aᵢ × Γ)].
fn closed_yy(robot: &ChaplyginRobot, gamma: &[f64; 3], i: usize, j: usize) -> Vec<f64> {
    let n = robot.actuators();
    let (a, delta) = connection(robot, gamma);
    let dj = d_delta(robot, gamma, &cross(&a[j], gamma));
    let di = d_delta(robot, gamma, &cross(&a[i], gamma));
    let v = DVector::from_fn(n, |k, _| dj[(k, i)] + di[(k, j)]);
    let dd = delta.lu().solve(&v).expect("Δ invertible");
    let mut out: Vec<f64> = (0..3)
        .map(|r| -(0..n).map(|k| a[k][r] * dd[k]).sum::<f64>())
        .collect();
    out.extend(dd.iter());
    out
}

fn state(mech: &MechanicalSystem, gamma: &[f64; 3]) -> Vec<f64> {
    mech.rest_state(gamma)
}

/// A random rotor top (J about C, columns, ρ_c) resting at Γ_e = ±ρ_c/|ρ_c|.
fn random_rotor_top(rng: &mut Rng, n: usize) -> (ChaplyginParams, [f64; 3]) {
    let (columns, inertias) = random_rotors(rng, n);
    let d = rng.vec3(4.0, 6.0);
    let o = rng.vec3(-0.3, 0.3);
    let com = random_unit(&mut rng.0).map(|c| 0.1 * c);
    let sign = if rng.next() < 0.5 { -1.0 } else { 1.0 };
    let p = ChaplyginParams {
        radius: rng.range(0.5, 1.5),
        mass: rng.range(1.0, 3.0),
        inertia: [[d[0], o[0], o[1]], [o[0], d[1], o[2]], [o[1], o[2], d[2]]],
        com,
        gravity: 9.81,
        actuators: Actuators::Rotors { columns, inertias },
    };
    (p, com.map(|c| sign * c / 0.1))
}

/// Rotor columns with components in [−0.8, 0.8] and the physical axial
/// inertias |cᵢ| (cᵢ = Iᵢ bᵢ, |bᵢ| = 1).
fn random_rotors(rng: &mut Rng, n: usize) -> (Vec<[f64; 3]>, Vec<f64>) {
    let columns: Vec<[f64; 3]> = (0..n).map(|_| rng.vec3(-0.8, 0.8)).collect();
    let inertias = columns.iter().map(|c| norm(c)).collect();
    (columns, inertias)
}

/// A random two-slider top resting at Γ_e = ±ρ_c/|ρ_c|.
fn random_slider_top(rng: &mut Rng) -> (ChaplyginParams, [f64; 3]) {
    let d = rng.vec3(3.0, 5.0);
    let com = random_unit(&mut rng.0).map(|c| 0.1 * c);
    let p = ChaplyginParams {
        radius: rng.range(0.5, 1.5),
        mass: 2.0,
        inertia: [[d[0], 0.1, 0.0], [0.1, d[1], -0.1], [0.0, -0.1, d[2]]],
        com,
        gravity: 9.81,
        actuators: Actuators::Sliders {
            axes: vec![rng.vec3(-1.0, 1.0), rng.vec3(-1.0, 1.0)],
            offsets: vec![rng.vec3(-0.3, 0.3), rng.vec3(-0.3, 0.3)],
            masses: vec![rng.range(0.1, 0.3), rng.range(0.1, 0.3)],
        },
    };
    (p, com.map(|c| -c / 0.1))
}

// --- 1. symmetric products vs closed forms --------------------------------

fn assert_yy_closed_form(robot: &ChaplyginRobot, gamma: &[f64; 3], what: &str) -> f64 {
    let mech = MechanicalSystem::new(robot).expect("model");
    let p = products(&mech, &state(&mech, gamma)).expect("products");
    let n = robot.actuators();
    let mut worst = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let c = closed_yy(robot, gamma, i, j);
            let e = dist(&p.yy[i][j], &c);
            assert!(
                e <= 1e-10,
                "{what}: <Y{}:Y{}> AD {:?} vs closed {c:?}",
                i + 1,
                j + 1,
                p.yy[i][j]
            );
            worst = worst.max(e);
        }
    }
    worst
}

#[test]
fn rotor_products_match_the_closed_form_at_equilibrium() {
    let sphere = robot(ChaplyginParams::paper_sphere());
    let top = robot(ChaplyginParams::paper_top());
    let mut worst = assert_yy_closed_form(&sphere, &E3, "paper sphere");
    worst = worst.max(assert_yy_closed_form(&top, &E3, "paper top"));
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    for _ in 0..5 {
        let (p, g) = random_rotor_top(&mut rng, 3);
        worst = worst.max(assert_yy_closed_form(&robot(p), &g, "random top"));
    }
    // The sphere: at every attitude (every rest state is an equilibrium).
    for _ in 0..5 {
        let g = random_unit(&mut rng.0);
        worst = worst.max(assert_yy_closed_form(&sphere, &g, "sphere, random Γ"));
    }
    eprintln!("max |<Yi:Yj>_AD − [−A; I]DΔij| = {worst:.3e}");
    // The products are not trivially zero.
    let mech = MechanicalSystem::new(&top).expect("model");
    let p = products(&mech, &state(&mech, &E3)).expect("products");
    assert!(norm(&p.yy[0][1]) > 1e-3);
}

#[test]
fn yy_products_lie_in_span_y_for_rotors() {
    // [−A; I]DΔ ∈ span{Yⱼ}: the bad products of degree 2 are good-span.
    for p in [
        ChaplyginParams::paper_sphere(),
        ChaplyginParams::paper_top(),
    ] {
        let r = report(p, E3);
        for b in &r.bad_products {
            assert!(b.in_span && b.relative < 1e-12, "{b:?}");
        }
    }
}

#[test]
fn gravity_products_match_the_closed_form() {
    let mut rng = Rng(77);
    let mut cases: Vec<(ChaplyginParams, [f64; 3])> = vec![(ChaplyginParams::paper_top(), E3)];
    cases.extend((0..4).map(|_| random_rotor_top(&mut rng, 3)));
    let mut worst = 0.0f64;
    for (p, g) in cases {
        let robot = robot(p);
        let mech = MechanicalSystem::new(&robot).expect("model");
        let q = state(&mech, &g);
        let pr = products(&mech, &q).expect("products");
        assert!(norm(&pr.yg) < 1e-14, "Yg(qe) = {:?}", pr.yg);
        let (a, _) = connection(&robot, &g);
        let par = robot.params();
        let jac = mech.gravity_jacobian(&q);
        for (i, ai) in a.iter().enumerate() {
            // ⟨Yg:Yᵢ⟩(Γe) = m_T g M⁻¹[Γe × (ρc × Aᵢ); 0].
            let t = cross(&g, &cross(&par.com, ai)).map(|c| c * par.mass * par.gravity);
            let e = dist(&pr.gy[i], &minv_top(&robot, &g, &t));
            // ⟨Yg:Yᵢ⟩ = 𝒜Yᵢ and ⟨Yg:⟨Yg:Yᵢ⟩⟩ = 𝒜²Yᵢ at an equilibrium.
            let ay = apply(&jac, &pr.y[i]);
            let gg = SymField::product(
                SymField::Gravity,
                SymField::product(SymField::Gravity, SymField::Input(i)),
            );
            let e2 = dist(&mech.eval(&gg, &q).expect("eval"), &apply(&jac, &ay));
            assert!(
                e <= 1e-10 && dist(&ay, &pr.gy[i]) <= 1e-10 && e2 <= 1e-10,
                "{e} {e2}"
            );
            worst = worst.max(e).max(e2);
        }
    }
    eprintln!("max |<Yg:Yi>_AD − closed form| (and 𝒜 checks) = {worst:.3e}");
}

fn apply(columns: &[Vec<f64>], x: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; columns[0].len()];
    for (c, xi) in columns.iter().zip(x) {
        out.iter_mut().zip(c).for_each(|(o, ci)| *o += ci * xi);
    }
    out
}

#[test]
fn slider_products_match_the_closed_forms() {
    let mut rng = Rng(2024);
    let mut cases = vec![(two_slider_top(), E3)];
    cases.extend((0..4).map(|_| random_slider_top(&mut rng)));
    let mut worst = 0.0f64;
    for (p, g) in cases {
        let robot = robot(p);
        let mech = MechanicalSystem::new(&robot).expect("model");
        let pr = products(&mech, &state(&mech, &g)).expect("products");
        let par = robot.params().clone();
        let Actuators::Sliders { axes, masses, .. } = &par.actuators else {
            unreachable!()
        };
        let (a, _) = connection(&robot, &g);
        let (aa, mt, grav) = (par.radius, par.mass, par.gravity);
        for i in 0..2 {
            for j in 0..2 {
                // M⟨Yᵢ:Yⱼ⟩ top = a[−(mᵢνᵢ·Aⱼ + mⱼνⱼ·Aᵢ)Γe + mⱼ(νⱼ·Γe)Aᵢ + mᵢ(νᵢ·Γe)Aⱼ].
                let c0 = masses[i] * dot(&axes[i], &a[j]) + masses[j] * dot(&axes[j], &a[i]);
                let (cj, ci) = (masses[j] * dot(&axes[j], &g), masses[i] * dot(&axes[i], &g));
                let closed: Vec<f64> = (0..3)
                    .map(|k| aa * (-c0 * g[k] + cj * a[i][k] + ci * a[j][k]))
                    .collect();
                let e = dist(&m_top(&robot, &g, &pr.yy[i][j]), &closed);
                assert!(e <= 1e-10, "M<Y{i}:Y{j}> top: {e}");
                worst = worst.max(e);
            }
            // ⟨Yg:Yᵢ⟩ = g M⁻¹[Γe × (m_T ρc × Aᵢ + mᵢνᵢ); 0].
            let mrc = par.com.map(|c| mt * c);
            let inner = cross(&mrc, &a[i]);
            let s: [f64; 3] = std::array::from_fn(|k| inner[k] + masses[i] * axes[i][k]);
            let t = cross(&g, &s).map(|c| grav * c);
            let e = dist(&pr.gy[i], &minv_top(&robot, &g, &t));
            assert!(e <= 1e-10, "<Yg:Y{i}>: {e}");
            worst = worst.max(e);
        }
    }
    eprintln!("sliders: max |AD − closed form| = {worst:.3e}");
}

#[test]
fn products_are_symmetric() {
    let robot = robot(two_slider_top());
    let mech = MechanicalSystem::new(&robot).expect("model");
    let q = state(&mech, &E3);
    let (y1, y2) = (SymField::Input(0), SymField::Input(1));
    let a = mech
        .eval(&SymField::product(y1.clone(), y2.clone()), &q)
        .expect("eval");
    let b = mech.eval(&SymField::product(y2, y1), &q).expect("eval");
    assert!(dist(&a, &b) <= 1e-13);
}

// --- 2. the cases of Sec. 5 ----------------------------------------------

#[test]
fn three_rotors_have_a_nonsingular_connection() {
    for (p, name) in [
        (ChaplyginParams::paper_sphere(), "sphere"),
        (ChaplyginParams::paper_top(), "top"),
    ] {
        let r = report(p.clone(), E3);
        let c = &r.connection;
        let smin = c.sampled_min_singular_value.expect("three rotors");
        eprintln!(
            "{name}, 3 rotors: σ(A(e3)) = {:?}, min σ3 over {} random Γ = {smin:.6}; verdict {:?} ({})",
            c.singular_values, c.samples, r.verdict, r.source
        );
        assert!(smin > 0.1, "{smin}");
        assert_eq!(r.verdict, Verdict::Controllable, "{}", r.reason);
        assert!(r.fibre_accessibility.accessible);
        // Independent of the sampler: a second set of attitudes.
        let robot = robot(p);
        let mut s = 99u64;
        let m = (0..50)
            .map(|_| min_singular_value(&robot, &random_unit(&mut s)))
            .fold(f64::INFINITY, f64::min);
        assert!(m > 0.1);
    }
    let top = report(ChaplyginParams::paper_top(), E3);
    assert_eq!(top.source, "Prop. 5.3(2)");
}

#[test]
fn two_rotor_top_lemma_5_2_identity() {
    let mut rng = Rng(5);
    let mut cases = vec![(two_rotor_top(), E3), (two_rotor_sphere(), E3)];
    cases.extend((0..5).map(|_| random_rotor_top(&mut rng, 2)));
    for (p, g) in cases {
        let r = robot(p);
        let t = two_actuator_check(&r, &g, 1e-10);
        let scale = t.gamma_dot_a1_a2.abs().max(1e-3);
        assert!(t.identity_residual <= 1e-12 * scale.max(1.0), "{t:?}");
        assert!(
            t.cofactor_residual <= 1e-13 && t.m11_gamma_residual <= 1e-13,
            "{t:?}"
        );
        assert!(t.independent);
    }
    let r = report(two_rotor_top(), E3);
    let t = r.two_actuators.as_ref().expect("two rotors");
    eprintln!(
        "two-rotor top: Γe·(A1×A2) = {:.6e}, JΓe·(M12(1)×M12(2)) = {:.6}, det M11 = {:.4}, residual {:.1e}",
        t.gamma_dot_a1_a2, t.j_gamma_dot_m12, t.det_m11, t.identity_residual
    );
    assert!((t.j_gamma_dot_m12 - 4.95).abs() < 1e-12);
    assert_eq!(r.verdict, Verdict::Controllable, "{}", r.reason);
    assert_eq!(r.source, "Lemma 5.2 and Prop. 5.3(1)");
}

#[test]
fn two_rotor_top_with_dependent_columns_is_inconclusive() {
    // M₁₂ columns in a vertical plane with JΓe = 5e₃: JΓe·(c₁ × c₂) = 0.
    let mut p = two_rotor_top();
    p.actuators = Actuators::Rotors {
        columns: vec![[1.0, 0.0, 0.2], [0.0, 0.0, 1.0]],
        inertias: vec![1.0; 2],
    };
    let r = report(p, E3);
    let t = r.two_actuators.as_ref().expect("two rotors");
    assert!(t.gamma_dot_a1_a2.abs() < 1e-15 && !t.independent, "{t:?}");
    assert_ne!(r.verdict, Verdict::Controllable);
}

/// Random appendix data: J = diag (3..8), rotor columns, a, m_T.
fn random_appendix(rng: &mut Rng) -> ChaplyginParams {
    let d = rng.vec3(3.0, 8.0);
    let (columns, inertias) = random_rotors(rng, 2);
    ChaplyginParams {
        radius: rng.range(0.5, 1.5),
        mass: rng.range(0.5, 3.0),
        inertia: [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]],
        com: [0.0; 3],
        gravity: 9.81,
        actuators: Actuators::Rotors { columns, inertias },
    }
}

/// The seed's printed bracketed factors (for comparison only).
fn seed_printed_determinant(p: &ChaplyginParams) -> f64 {
    let Actuators::Rotors { columns, .. } = &p.actuators else {
        unreachable!()
    };
    let (j1, j2) = (columns[0], columns[1]);
    let (a1, a2, a3) = (p.inertia[0][0], p.inertia[1][1], p.inertia[2][2]);
    let m = p.mass * p.radius * p.radius;
    let d12 = j1[1] * j2[0] - j1[0] * j2[1];
    let d13 = j1[2] * j2[0] - j1[0] * j2[2];
    let d23 = j1[2] * j2[1] - j1[1] * j2[2];
    let (s12, s13, s23) = (d12 * d12, d13 * d13, d23 * d23);
    let f1 = a3 * (a3 * a3 * s12 + a2 * a2 * s13 + a1 * a1 * s23)
        + m * (4.0 * a3 * a3 * s12
            + 3.0 * a2 * a2 * s13
            + 3.0 * a1 * a1 * s23
            + 2.0 * a3 * (a2 * s13 + a1 * s23))
        + m * m * (3.0 * a2 * s13 + 3.0 * a1 * s23 + a3 * (4.0 * s12 + s13 + s23));
    let f2 = a3 * (a3 + 2.0 * m) * s12 + a2 * (a2 + m) * s13 + a1 * (a1 + m) * s23;
    -p.radius * p.radius * d12 * f1 * f2 / (a3.powi(5) * (a1 + m).powi(5) * (a2 + m).powi(5))
}

#[test]
fn appendix_determinant_matches_the_corrected_closed_form() {
    let mut rng = Rng(0xC0FF_EE00_1234_5678);
    let (mut worst, mut ratios) = (0.0f64, Vec::new());
    for _ in 0..30 {
        let p = random_appendix(&mut rng);
        let seed = seed_printed_determinant(&p);
        let d = fibre_determinant(&robot(p), &E3).expect("determinant");
        let rel = d.relative_error.expect("closed form applies");
        assert!(
            rel <= 1e-8,
            "numeric {} closed {:?}",
            d.numeric,
            d.closed_form
        );
        worst = worst.max(rel);
        ratios.push(d.numeric / seed);
    }
    let (lo, hi) = ratios
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), r| (l.min(*r), h.max(*r)));
    eprintln!(
        "appendix det: max relative error {worst:.3e}; numeric/seed-printed in [{lo:.2}, {hi:.2}]"
    );
    // The seed's printed factors are off (design note §8.4).
    assert!(lo > 1.5, "{lo}");
    let d = fibre_determinant(&robot(two_rotor_sphere()), &E3).expect("determinant");
    eprintln!(
        "two_rotor_sphere: det = {:.6e} (closed form {:.6e}), Δ12 = {}",
        d.numeric,
        d.closed_form.unwrap_or(f64::NAN),
        d.delta12
    );
}

#[test]
fn appendix_first_brackets_are_as_printed() {
    // [Y1, Y2] at R_e = I: ω-part (1/Δ1)(−J01Δ23, J02Δ13, −(J03+2M)Δ12), x-part
    // a(1/Δ1)((2J02+M)Δ13, (2J01+M)Δ23), Δ1 = J03(J01+M)(J02+M) (§8.4).
    let mut rng = Rng(31);
    for _ in 0..5 {
        let p = random_appendix(&mut rng);
        let Actuators::Rotors { columns, .. } = &p.actuators else {
            unreachable!()
        };
        let (j1, j2) = (columns[0], columns[1]);
        let (a1, a2, a3) = (p.inertia[0][0], p.inertia[1][1], p.inertia[2][2]);
        let m = p.mass * p.radius * p.radius;
        let d12 = j1[1] * j2[0] - j1[0] * j2[1];
        let d13 = j1[2] * j2[0] - j1[0] * j2[2];
        let d23 = j1[2] * j2[1] - j1[1] * j2[2];
        let den = a3 * (a1 + m) * (a2 + m);
        let expected = [
            -a1 * d23 / den,
            a2 * d13 / den,
            -(a3 + 2.0 * m) * d12 / den,
            p.radius * (2.0 * a2 + m) * d13 / den,
            p.radius * (2.0 * a1 + m) * d23 / den,
        ];
        let kin = KinematicSystem::new(&robot(p.clone()));
        let q = kin.point(&E3);
        let b = Field::bracket(Field::Input(0), Field::Input(1));
        let v = fibre_components(&q, &eval_field(&kin, &b, &q).expect("bracket"));
        assert!(dist(&v, &expected) <= 1e-13, "{v:?} vs {expected:?}");
        // Y^A_1 itself: ω = −(J11/(J01+M), J12/(J02+M), J13/J03), ẋ = a(−ω₂... ) physical sign.
        let y1 = fibre_components(&q, &eval_field(&kin, &Field::Input(0), &q).expect("field"));
        let w = [-j1[0] / (a1 + m), -j1[1] / (a2 + m), -j1[2] / a3];
        let e = [w[0], w[1], w[2], p.radius * w[1], -p.radius * w[0]];
        assert!(dist(&y1, &e) <= 1e-14, "{y1:?} vs {e:?}");
    }
}

#[test]
fn appendix_second_brackets_match_the_corrected_entries() {
    // [Y1, [Y1, Y2]] at R_e = I: Υ21 as printed, Υ22 with its last Δ13 read as
    // Δ23, Υ23 corrected (design note §8.4); all over Δ2 = J03²(J01+M)²(J02+M)².
    let mut rng = Rng(8080);
    for _ in 0..5 {
        let p = random_appendix(&mut rng);
        let Actuators::Rotors { columns, .. } = &p.actuators else {
            unreachable!()
        };
        let (j1, j2) = (columns[0], columns[1]);
        let (a1, a2, a3) = (p.inertia[0][0], p.inertia[1][1], p.inertia[2][2]);
        let m = p.mass * p.radius * p.radius;
        let d12 = j1[1] * j2[0] - j1[0] * j2[1];
        let d13 = j1[2] * j2[0] - j1[0] * j2[2];
        let d23 = j1[2] * j2[1] - j1[1] * j2[2];
        let den = a3 * a3 * (a1 + m).powi(2) * (a2 + m).powi(2);
        let u21 = -2.0 * m * a3 * a3 * j1[1] * d12
            + a1 * (a3 * j1[1] * (a3 + 3.0 * m) * d12 + a2 * j1[2] * (a2 + m) * d13);
        let u22 = 2.0 * m * a3 * a3 * j1[0] * d12
            + a2 * (-a3 * j1[0] * (a3 + 3.0 * m) * d12 + a1 * j1[2] * (a1 + m) * d23);
        let u23 = -(a3 + 4.0 * m) * (a2 * a2 * j1[0] * d13 + a1 * a1 * j1[1] * d23)
            - 4.0 * m * m * (a2 * j1[0] * d13 + a1 * j1[1] * d23)
            + m * m
                * a3
                * (j1[2] * (j1[0] * j2[0] + j1[1] * j2[1])
                    - j2[2] * (j1[0].powi(2) + j1[1].powi(2)));
        let kin = KinematicSystem::new(&robot(p.clone()));
        let q = kin.point(&E3);
        let b = Field::bracket(
            Field::Input(0),
            Field::bracket(Field::Input(0), Field::Input(1)),
        );
        let v = fibre_components(&q, &eval_field(&kin, &b, &q).expect("bracket"));
        let expected = [u21 / den, u22 / den, u23 / den];
        assert!(dist(&v[..3], &expected) <= 1e-13, "{v:?} vs {expected:?}");
    }
}

#[test]
fn appendix_determinant_vanishes_when_delta12_is_zero() {
    // J₁₂J₂₁ = J₁₁J₂₂: 0.5·0.4 = 1·0.2.
    let mut p = two_rotor_sphere();
    p.inertia = [[4.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 6.0]];
    let (c1, c2) = ([1.0, 0.5, 0.3], [0.4, 0.2, 0.7]);
    p.actuators = Actuators::Rotors {
        columns: vec![c1, c2],
        inertias: vec![norm(&c1), norm(&c2)],
    };
    let d = fibre_determinant(&robot(p.clone()), &E3).expect("determinant");
    eprintln!(
        "Δ12 = 0: det = {:.3e} (Hadamard bound {:.3e}), closed form {:?}",
        d.numeric, d.hadamard_bound, d.closed_form
    );
    assert!(d.delta12.abs() < 1e-15);
    assert!(
        d.numeric.abs() <= 1e-10 * d.hadamard_bound.max(1.0),
        "{d:?}"
    );
    assert!(d.closed_form.expect("applies").abs() < 1e-15);
    // The same data with Δ₁₂ = 0.04 ≠ 0 gives a clearly nonzero determinant.
    let c1 = [1.0, 0.6, 0.3];
    p.actuators = Actuators::Rotors {
        columns: vec![c1, c2],
        inertias: vec![norm(&c1), norm(&c2)],
    };
    let d = fibre_determinant(&robot(p.clone()), &E3).expect("determinant");
    let closed = appendix_determinant([4.0, 5.0, 6.0], c1, c2, p.mass, p.radius);
    eprintln!(
        "Δ12 = {}: det = {:.4e} (Hadamard bound {:.3e}), closed form {closed:.4e}",
        d.delta12, d.numeric, d.hadamard_bound
    );
    assert!(d.numeric.abs() > 1e-3 * d.hadamard_bound);
    assert!((d.numeric - closed).abs() <= 1e-8 * closed.abs());
}

#[test]
fn two_rotor_sphere_is_fibre_controllable() {
    let r = report(two_rotor_sphere(), E3);
    let d = r.fibre_determinant.as_ref().expect("sphere, two rotors");
    assert!(d.relative_error.expect("closed form") <= 1e-8);
    assert!(r.fibre_accessibility.accessible);
    assert_eq!(r.verdict, Verdict::Controllable, "{}", r.reason);
    eprintln!(
        "two-rotor sphere: fibre σ = {:?}, det {:.6e}",
        r.fibre_accessibility.rank.singular_values, d.numeric
    );
    // The five Appendix columns are the fibre parts used by the determinant.
    let rb = robot(two_rotor_sphere());
    let kin = KinematicSystem::new(&rb);
    let cols = appendix_columns(&kin, &kin.point(&E3)).expect("columns");
    assert_eq!(cols.len(), 5);
}

#[test]
fn lemma_a1_fails_for_a_generic_slider_axis() {
    let r = report(one_slider_top([1.0, 2.0, 2.0]), E3);
    let c = r.single_input.as_ref().expect("single input");
    eprintln!(
        "one slider, ν ∝ (1,2,2): Krylov σ = {:?} (rank {}), residual {:.4e} (relative {:.4}), \
         scalar {:.4e}, |<Yg:Y>−𝒜Y| = {:.1e}",
        c.krylov.singular_values,
        c.krylov.rank,
        c.span.residual,
        c.span.relative,
        c.seed_scalar.unwrap_or(f64::NAN),
        c.product_vs_jacobian
    );
    assert!(!c.holds && c.span.relative > 1e-3);
    assert!(c.seed_scalar.expect("slider").abs() > 1e-4);
    assert!(c.product_vs_jacobian <= 1e-12);
    assert_eq!(c.krylov.rank, 3);
    assert_eq!(r.verdict, Verdict::NotControllable);
    assert!(r.source.starts_with("Lemma A.1"));
}

#[test]
fn lemma_a1_holds_for_a_vertical_slider_axis() {
    let r = report(one_slider_top(E3), E3);
    let c = r.single_input.as_ref().expect("single input");
    eprintln!(
        "one slider, ν = e3: Krylov σ = {:?}, residual {:.3e} (relative {:.3e}), scalar {:.1e}",
        c.krylov.singular_values,
        c.span.residual,
        c.span.relative,
        c.seed_scalar.unwrap_or(f64::NAN)
    );
    assert!(c.holds && c.span.relative <= 1e-12, "{c:?}");
    assert!(c.seed_scalar.expect("slider").abs() <= 1e-15);
    assert_ne!(r.verdict, Verdict::NotControllable);
}

#[test]
fn lemma_a1_matches_the_scalar_condition_on_random_axes() {
    // The Krylov test fails exactly when (ν·Γe)(A·Γe) − ν·A ≠ 0.
    let mut rng = Rng(4242);
    for _ in 0..6 {
        let axis = rng.vec3(-1.0, 1.0);
        let r = report(one_slider_top(axis), E3);
        let c = r.single_input.as_ref().expect("single input");
        let s = c.seed_scalar.expect("slider");
        assert_eq!(c.holds, s.abs() < 1e-12, "{axis:?}: {s} {:?}", c.span);
    }
}

#[test]
fn two_sliders_fail_the_sufficient_condition() {
    let r = report(two_slider_top(), E3);
    let c = r.sliders.as_ref().expect("sliders");
    eprintln!(
        "two sliders: |(νi·Γe)Ai − (νi·Ai)Γe| = {:?}, sin∠(Ai, Γe) = {:?}, union σ = {:?}; {:?}: {}",
        c.identity_residuals, c.collinearity, c.union_span.singular_values, r.verdict, r.reason
    );
    assert!(!c.holds);
    assert!(c.identity_residuals.iter().all(|x| *x > 1e-3));
    assert!(c.collinearity.iter().all(|x| *x > 1e-2));
    assert!(r.bad_products.iter().all(|b| !b.in_span));
    assert_eq!(r.verdict, Verdict::Inconclusive);
    // The AD bad product ⟨Yᵢ:Yᵢ⟩ has M-top block 2a mᵢ[(νᵢ·Γe)Aᵢ − (νᵢ·Aᵢ)Γe].
    let robot = robot(two_slider_top());
    let mech = MechanicalSystem::new(&robot).expect("model");
    let p = products(&mech, &state(&mech, &E3)).expect("products");
    for i in 0..2 {
        let t = m_top(&robot, &E3, &p.yy[i][i]);
        assert!((norm(&t) - 2.0 * 0.2 * c.identity_residuals[i]).abs() < 1e-12);
    }
}

#[test]
fn sliders_collinear_with_gamma_pass_the_identity() {
    // Sliders on the vertical through C: M₁₂ = mᵢ(ρᵢ₀ + aΓ) × νᵢ = 0, Aᵢ = 0.
    let mut p = two_slider_top();
    p.actuators = Actuators::Sliders {
        axes: vec![E3, E3],
        offsets: vec![[0.0, 0.0, -0.3], [0.0, 0.0, 0.2]],
        masses: vec![0.2, 0.2],
    };
    let r = report(p, E3);
    let c = r.sliders.as_ref().expect("sliders");
    assert!(c.identity_residuals.iter().all(|x| *x < 1e-15));
    // Nothing rotates the body: the union does not span, the fibre is not accessible.
    assert!(c.union_span.rank < 3 && !c.holds);
    assert_eq!(r.verdict, Verdict::Inconclusive);
}

#[test]
fn fibre_accessibility_by_kinematic_brackets() {
    let cases = [
        (ChaplyginParams::paper_sphere(), 5),
        (ChaplyginParams::paper_top(), 5),
        (two_rotor_sphere(), 5),
        (two_rotor_top(), 5),
    ];
    for (p, rank) in cases {
        let r = report(p, E3);
        let f = &r.fibre_accessibility;
        eprintln!(
            "{}: fibre rank {} σ = {:?}",
            r.case, f.rank.rank, f.rank.singular_values
        );
        assert_eq!(f.rank.rank, rank);
    }
    // One rotor: a single field has no brackets, rank 1.
    let mut p = ChaplyginParams::paper_sphere();
    p.actuators = Actuators::Rotors {
        columns: vec![[1.0, 0.1, 0.1]],
        inertias: vec![1.0],
    };
    let r = report(p, E3);
    assert_eq!(r.fibre_accessibility.rank.rank, 1);
    assert_eq!(r.verdict, Verdict::Inconclusive);
}

/// M⟨⟨X:Y⟩:W⟩ top block at Γe = e₃.
fn nested_top(robot: &ChaplyginRobot, x: SymField, y: SymField, w: SymField) -> (Vec<f64>, f64) {
    let mech = MechanicalSystem::new(robot).expect("model");
    let v = mech
        .eval(
            &SymField::product(SymField::product(x, y), w),
            &state(&mech, &E3),
        )
        .expect("eval");
    (m_top(robot, &E3, &v), norm(&v))
}

#[test]
fn case_ii3_nested_gravity_product_has_no_vertical_component() {
    // Top, three rotors, Γe·A₁ = Γe·A₂ = 0 (M₁₁(e₃) has e₃ as an eigenvector and
    // c₁, c₂ ⊥ e₃): the seed claims the Γe-component of M⟨⟨Yg:Y1⟩:Y2⟩ is
    // β Γe·(A1×A2) with β ≠ 0. Exact AD gives β = 0 (design note §8.2).
    let mut p = ChaplyginParams::paper_top();
    p.inertia = [[4.0, 0.3, 0.0], [0.3, 5.0, 0.0], [0.0, 0.0, 6.0]];
    p.actuators = Actuators::Rotors {
        columns: vec![[1.0, 0.3, 0.0], [-0.2, 0.8, 0.0], [0.1, 0.2, 1.0]],
        inertias: vec![1.1, 0.9, 1.1],
    };
    let robot = robot(p);
    let (a, _) = connection(&robot, &E3);
    assert!(a[0][2].abs() < 1e-15 && a[1][2].abs() < 1e-15);
    let (y1, y2, g) = (SymField::Input(0), SymField::Input(1), SymField::Gravity);
    let (t, size) = nested_top(&robot, g, y1.clone(), y2);
    let (t111, s111) = nested_top(&robot, y1.clone(), y1.clone(), y1.clone());
    let paper = self::robot(ChaplyginParams::paper_top());
    let (tp, sp) = nested_top(&paper, y1.clone(), y1.clone(), y1);
    eprintln!(
        "Case II.3: |<<Yg:Y1>:Y2>| = {size:.3e}, M-top {t:?}; Γe·(A1×A2) = {:.4e}; \
         |<<Y1:Y1>:Y1>| = {s111:.3e}, M-top {t111:?}; paper top: |<<Y1:Y1>:Y1>| = {sp:.3e}, M-top {tp:?}",
        cross(&a[0], &a[1])[2]
    );
    assert!(size > 1e-4);
    assert!(t[2].abs() <= 1e-12 * size, "β ≠ 0? {t:?}");
}

// --- 3. API ----------------------------------------------------------------

#[test]
fn non_equilibria_and_bad_options_are_rejected() {
    let top = robot(ChaplyginParams::paper_top());
    let e = analyze(&top, [1.0, 0.0, 0.0], &opts()).expect_err("not an equilibrium");
    assert!(
        matches!(e, ControllabilityError::NotEquilibrium { .. }),
        "{e}"
    );
    assert!(e.to_string().contains("ρc ∥ Γe"));
    let e = analyze(&top, [0.0; 3], &opts()).expect_err("zero Γ");
    assert!(matches!(e, ControllabilityError::InvalidOption { .. }));
    let bad = ControllabilityOptions {
        bracket_degree: 9,
        ..opts()
    };
    assert!(analyze(&top, E3, &bad).is_err());
    // The upside-down top is an equilibrium too (Γe = −e₃), and so is any Γ for the sphere.
    assert!(analyze(&top, [0.0, 0.0, -2.0], &opts()).is_ok());
    let sphere = robot(ChaplyginParams::paper_sphere());
    let r = analyze(&sphere, [0.3, -0.4, 0.5], &opts()).expect("sphere");
    assert!((norm(&r.gamma_e) - 1.0).abs() < 1e-15);
    assert_eq!(r.verdict, Verdict::Controllable);
}

#[test]
fn the_report_serializes() {
    fn is_serialize<T: serde::Serialize>(_: &T) {}
    let r = report(two_rotor_top(), E3);
    is_serialize(&r);
    assert_eq!(r.case, "top with 2 rotors");
    assert_eq!(r.products.len(), 2 + 3 + 2);
    assert!(r.gravity_at_equilibrium < 1e-14);
}
