//! Motion planning of the Chaplygin sphere/top: the perturbative planner of
//! Sec. 6 against the design note's reference values (chaplygin.md §6–§7),
//! and exact planning on the full dynamics, re-checked by an independent
//! fixed-step RK4 simulation of the returned torques.

use std::f64::consts::PI;

use nonholonomic::plan::RefinementMethod;
use nonholonomic::sim::IntegratorOptions;
use nonholonomic::system::ControlAffine;
use nonholonomic_models::chaplygin::exact::{ExactOptions, InitialControl, plan_exact};
use nonholonomic_models::chaplygin::perturbation::{
    Family, ManeuverResult, PerturbationError, PerturbationOptions, PerturbativePlan,
    maneuver_result, plan_perturbative, simulate_plan,
};
use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot, OMEGA, POS, SHAPE};

const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

fn sphere() -> ChaplyginRobot {
    ChaplyginRobot::new(ChaplyginParams::paper_sphere()).expect("paper sphere")
}

/// The paper's top with the gravity torque coefficient m_T g = 1 its printed
/// results need (design note §7.3).
fn top() -> ChaplyginRobot {
    let mut p = ChaplyginParams::paper_top();
    p.gravity = 0.5;
    ChaplyginRobot::new(p).expect("paper top")
}

struct Example {
    name: &'static str,
    robot: ChaplyginRobot,
    opts: PerturbationOptions,
}

fn examples() -> Vec<Example> {
    vec![
        Example {
            name: "sphere rotation",
            robot: sphere(),
            opts: PerturbationOptions {
                zf: [0.006, -0.006, 0.006],
                x_tilde_3: Some(0.0),
                k: [4, 3, 2, 2],
                ..Default::default()
            },
        },
        Example {
            name: "sphere translation",
            robot: sphere(),
            opts: PerturbationOptions {
                xf: [-0.0025, 0.0025],
                x_tilde_3: Some(-0.00075),
                k: [2, 3, 4, 4],
                ..Default::default()
            },
        },
        Example {
            name: "top rotation",
            robot: top(),
            opts: PerturbationOptions {
                zf: [0.0, 0.0, 0.1],
                omega_tilde: 20.0 * PI,
                ..Default::default()
            },
        },
        Example {
            name: "top translation",
            robot: top(),
            opts: PerturbationOptions {
                xf: [-1e-6, 1e-6],
                x_tilde_3: Some(-7e-7),
                omega_v: 5.0 * PI,
                omega_tilde: 20.0 * PI,
                ..Default::default()
            },
        },
    ]
}

fn integ() -> IntegratorOptions {
    IntegratorOptions {
        rtol: 1e-11,
        atol: 1e-14,
        max_steps: 200_000,
    }
}

fn run(e: &Example) -> (PerturbativePlan, ManeuverResult) {
    let plan = plan_perturbative(&e.robot, &e.opts).expect(e.name);
    let tr = simulate_plan(&e.robot, &plan, &IDENTITY, 200, &integ()).expect(e.name);
    let r = maneuver_result(&e.robot, &tr, &IDENTITY, &e.opts.zf, &e.opts.xf, &tr.u);
    (plan, r)
}

/// Each |got − want| within one unit of the last digit the design note
/// prints (`unit`): its values are rounded from a computation with its own
/// integrator, so the last digit may differ by one.
fn assert_digits(what: &str, got: &[f64], want: &[f64], unit: f64) {
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() <= unit * 1.0001,
            "{what}: got {got:?}, design note {want:?} (last digit {unit:e})"
        );
    }
}

#[test]
fn plan_parameters_match_the_design_note() {
    let ex = examples();
    let plans: Vec<PerturbativePlan> = ex
        .iter()
        .map(|e| plan_perturbative(&e.robot, &e.opts).expect(e.name))
        .collect();
    // §6: recomputed from the paper's formulas.
    assert_digits(
        "sphere rotation a",
        &plans[0].a,
        &[0.2965, 0.3247, -0.2203, 0.1762],
        1e-4,
    );
    assert_digits(
        "sphere rotation b",
        &plans[0].b,
        &[-0.011516, 0.013949, -0.013612],
        1e-6,
    );
    assert_digits(
        "sphere translation a",
        &plans[1].a,
        &[0.1333, 0.1333, -0.2455, -0.2455],
        1e-4,
    );
    assert_digits(
        "sphere translation b",
        &plans[1].b,
        &[-0.0017417, -0.0017435, -0.0007258],
        1e-7,
    );
    assert_digits(
        "top rotation b",
        &plans[2].b,
        &[0.462963, 0.462963, -5.092593],
        1e-6,
    );
    assert_eq!(plans[2].t1, 0.0, "top rotation: stage 1 skipped (d = 0)");
    assert_digits(
        "top translation a",
        &plans[3].a,
        &[0.0547, 0.0547, -0.0581, -0.0581],
        1e-4,
    );
    assert_digits(
        "top translation b",
        &plans[3].b,
        &[-3.8870e-5, -3.8870e-5, -5.2426e-5],
        1e-9,
    );
    assert_eq!(plans[0].family, Family::Sphere);
    assert_eq!(plans[3].family, Family::Top);
    assert!((plans[3].horizon - 0.5).abs() < 1e-15 && (plans[3].t1 - 0.4).abs() < 1e-15);
    assert!((plans[0].horizon - 4.0 * PI).abs() < 1e-14);
}

#[test]
fn amplitudes_solve_the_integral_conditions_exactly() {
    // I(T₁) = π/ω_v² (−a₁a₂, −a₁a₃₂, a₂a₃₁) = I*, and the minimum of Σa²
    // over the one-parameter family of solutions.
    for e in examples() {
        let p = plan_perturbative(&e.robot, &e.opts).expect(e.name);
        if p.t1 == 0.0 {
            continue; // stage 1 skipped: a = 0
        }
        let pred = p.predicted_integrals();
        for k in 0..3 {
            assert!(
                (pred[k] - p.i_star[k]).abs()
                    <= 1e-14 * p.i_star.iter().map(|v| v.abs()).sum::<f64>(),
                "{}: {pred:?} vs {:?}",
                e.name,
                p.i_star
            );
        }
        {
            let cost = |s: f64| {
                // a₁ → s a₁ keeps I if a₂, a₃₂ scale by 1/s and a₃₁ by s.
                let a = p.a;
                (s * a[0]).powi(2) + (a[1] / s).powi(2) + (s * a[2]).powi(2) + (a[3] / s).powi(2)
            };
            assert!(
                cost(1.0) <= cost(1.001) && cost(1.0) <= cost(0.999),
                "{}",
                e.name
            );
        }
    }
}

#[test]
fn families_end_at_rest_and_reach_the_integrals() {
    // v^(k)(T₁) = 0 (k = 1, 2 for the sphere; 1..4 for the top), and
    // I_ij(T₁) = ∫ s_i w_j by Simpson's rule equals the closed form.
    for e in examples()
        .into_iter()
        .filter(|e| e.opts.zf != [0.0, 0.0, 0.1])
    {
        let p = plan_perturbative(&e.robot, &e.opts).expect(e.name);
        let end = p.signals(p.t1);
        let kmax = if p.family == Family::Top { 5 } else { 3 };
        let scale = p.a.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for (i, sig) in end.iter().enumerate() {
            for (k, v) in sig.iter().enumerate().take(kmax).skip(1) {
                assert!(v.abs() < 1e-13 * scale, "{}: v{i}^({k})(T1) = {v}", e.name);
            }
        }
        let n = 20_000;
        let h = p.t1 / n as f64;
        let mut integral = [0.0; 3];
        for k in 0..=n {
            let w = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let s = p.signals(k as f64 * h);
            let pairs = [(0, 1), (0, 2), (1, 2)];
            for (c, (i, j)) in pairs.iter().enumerate() {
                integral[c] += w * h / 3.0 * s[*i][2] * s[*j][1];
            }
        }
        for c in 0..3 {
            assert!(
                (integral[c] - p.i_star[c]).abs() < 1e-9 * p.i_star[c].abs().max(1e-12),
                "{}: ∫ s w = {integral:?}, I* = {:?}",
                e.name,
                p.i_star
            );
        }
        // Stage 2 ends at rest too: w(T) = 0.
        let fin = p.signals(p.horizon);
        assert!(fin.iter().all(|s| s[1].abs() < 1e-12 * scale.max(1e-6)));
    }
}

#[test]
fn final_states_match_the_design_note_reproduction_table() {
    let ex = examples();
    let r: Vec<ManeuverResult> = ex.iter().map(|e| run(e).1).collect();
    // §7 "reference, recomputed plan" rows, to the digits printed there.
    assert_digits(
        "sphere rot z",
        &r[0].z_final,
        &[0.006159, -0.006086, 0.005721],
        1e-6,
    );
    assert_digits(
        "sphere rot x",
        &r[0].x_final,
        &[-0.0571e-3, -0.9919e-3],
        1e-7,
    );
    assert_digits("sphere rot |w|", &[r[0].omega_final_inf], &[1.212e-5], 1e-8);
    assert_digits(
        "sphere rot |rdot|",
        &[r[0].rdot_final_inf],
        &[8.248e-5],
        1e-8,
    );
    assert_digits(
        "sphere trans z",
        &r[1].z_final,
        &[0.0754e-3, -0.1027e-3, -0.0437e-3],
        1e-7,
    );
    assert_digits("sphere trans x", &r[1].x_final, &[-0.00274, 0.00224], 1e-5);
    assert_digits(
        "sphere trans |w|",
        &[r[1].omega_final_inf],
        &[6.098e-6],
        1e-9,
    );
    assert_digits(
        "sphere trans |rdot|",
        &[r[1].rdot_final_inf],
        &[4.454e-5],
        1e-8,
    );
    // Top rotation: Γ stays e₃ and K ≡ 0: exact up to the integrator.
    assert!((r[2].z_final[2] - 0.1).abs() < 1e-12);
    assert!(r[2].z_final[..2].iter().all(|v| v.abs() < 1e-14));
    assert!(r[2].x_final.iter().all(|v| v.abs() < 1e-14));
    assert!(r[2].omega_final_inf < 1e-11 && r[2].rdot_final_inf < 1e-10);
    // Top translation: every printed digit of the paper (with m_T g = 1 and
    // the gravity term of the transformation), x₂'s sign typo corrected.
    assert_digits(
        "top trans z",
        &r[3].z_final,
        &[0.2927e-7, 0.0919e-7, -0.0400e-7],
        1e-11,
    );
    assert_digits("top trans x", &r[3].x_final, &[-0.1001e-5, 0.0976e-5], 1e-9);
    assert_digits("top trans |w|", &[r[3].omega_final_inf], &[8.489e-8], 1e-11);
    assert_digits(
        "top trans |rdot|",
        &[r[3].rdot_final_inf],
        &[5.286e-7],
        1e-10,
    );
}

#[test]
fn the_gravity_term_matters_for_the_top() {
    // Design note §7.1: without the gravity term of the control
    // transformation ‖ω(T)‖ = 8.478e-8 instead of 8.489e-8; with g = 9.81
    // the result moves away from the paper's (§7 last row).
    let e = &examples()[3];
    let mut p = ChaplyginParams::paper_top();
    p.gravity = 9.81;
    let physical = ChaplyginRobot::new(p).expect("top");
    let plan = plan_perturbative(&physical, &e.opts).expect("plan");
    let tr = simulate_plan(&physical, &plan, &IDENTITY, 100, &integ()).expect("sim");
    let r = maneuver_result(&physical, &tr, &IDENTITY, &e.opts.zf, &e.opts.xf, &tr.u);
    assert_digits("g = 9.81 |w|", &[r.omega_final_inf], &[5.49e-7], 1e-9);
    assert_digits("g = 9.81 z2", &[r.z_final[1]], &[1.461e-7], 1e-10);
}

#[test]
fn auto_x_tilde_minimises_the_amplitudes() {
    let s = sphere();
    let base = PerturbationOptions {
        xf: [-0.0025, 0.0025],
        k: [2, 3, 4, 4],
        ..Default::default()
    };
    let auto = plan_perturbative(&s, &base).expect("auto");
    let cost = |p: &PerturbativePlan| p.a.iter().map(|v| v * v).sum::<f64>();
    for c in [-0.002, -0.00075, 0.0, 0.001] {
        let fixed = plan_perturbative(
            &s,
            &PerturbationOptions {
                x_tilde_3: Some(c),
                ..base.clone()
            },
        )
        .expect("fixed");
        assert!(cost(&auto) <= cost(&fixed) * (1.0 + 1e-9), "x~3 = {c}");
    }
    // For the top's vertical rotation the minimum is d = 0 (stage 1 skipped).
    let t = top();
    let p = plan_perturbative(
        &t,
        &PerturbationOptions {
            zf: [0.0, 0.0, 0.1],
            omega_tilde: 20.0 * PI,
            ..Default::default()
        },
    )
    .expect("top");
    assert_eq!(p.t1, 0.0);
    assert!((p.x_tilde[2] - 0.1).abs() < 1e-12);
}

#[test]
fn rotors_are_relabelled_when_nu1_vanishes() {
    // Pick x̃ − zf = Pe·(0, 1, 1)·c so that I*₁₂ = 0 for the model's labels.
    let s = sphere();
    let a: Vec<[f64; 3]> = s.connection(&[0.0, 0.0, 1.0], &[0.0; 3]).0;
    let cr = |u: &[f64; 3], v: &[f64; 3]| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let (p13, p23) = (cr(&a[0], &a[2]), cr(&a[1], &a[2]));
    let d: Vec<f64> = (0..3).map(|k| 1e-3 * (p13[k] + p23[k])).collect();
    // x̃ = d (zf = 0): xf = (a x̃₂, −a x̃₁), x̃₃ = d₃.
    let opts = PerturbationOptions {
        xf: [d[1], -d[0]],
        x_tilde_3: Some(d[2]),
        ..Default::default()
    };
    let p = plan_perturbative(&s, &opts).expect("relabelled plan");
    assert_ne!(p.relabel, [0, 1, 2], "relabelling expected");
    let tr = simulate_plan(&s, &p, &IDENTITY, 50, &integ()).expect("sim");
    let r = maneuver_result(&s, &tr, &IDENTITY, &opts.zf, &opts.xf, &tr.u);
    // A perturbative result: the error is second order in the maneuver size.
    let size = (opts.xf[0].powi(2) + opts.xf[1].powi(2)).sqrt();
    assert!(r.configuration_error < 0.2 * size, "{r:?}");
}

#[test]
fn bad_planner_input_is_reported() {
    let s = sphere();
    let bad = [
        PerturbationOptions {
            zf: [f64::NAN, 0.0, 0.0],
            ..Default::default()
        },
        PerturbationOptions {
            omega_v: 0.0,
            ..Default::default()
        },
        PerturbationOptions {
            k: [3, 3, 2, 2],
            ..Default::default()
        },
        PerturbationOptions {
            zf: [4.0, 0.0, 0.0],
            ..Default::default()
        },
    ];
    for o in bad {
        assert!(matches!(
            plan_perturbative(&s, &o),
            Err(PerturbationError::Invalid { .. })
        ));
    }
    // The top must start at an equilibrium (Γe × ρ_c = 0).
    let t = top();
    let tilted = PerturbationOptions {
        start: nonholonomic_models::chaplygin::rotation::quat_exp(&[0.3, 0.0, 0.0]),
        ..Default::default()
    };
    assert!(matches!(
        plan_perturbative(&t, &tilted),
        Err(PerturbationError::Invalid { .. })
    ));
    // Singular A(Γe): three parallel rotor axes.
    let mut p = ChaplyginParams::paper_sphere();
    p.actuators = nonholonomic_models::chaplygin::Actuators::Rotors {
        columns: vec![[0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.5]],
        inertias: vec![1.0; 3],
    };
    let singular = ChaplyginRobot::new(p).expect("valid body");
    let err =
        plan_perturbative(&singular, &PerturbationOptions::default()).expect_err("singular A");
    assert!(matches!(err, PerturbationError::Singular { .. }), "{err}");
}

// ---------------------------------------------------------------------------
// Exact planning.

fn exact_opts(robot: &ChaplyginRobot, zf: [f64; 3], xf: [f64; 2], horizon: f64) -> ExactOptions {
    ExactOptions::new(robot, zf, xf, horizon)
}

/// Fourier torques written out independently of `nonholonomic::param`:
/// φ₀ = 1/√T, φ₂ⱼ₋₁ = √(2/T) sin(2πjt/T), φ₂ⱼ = √(2/T) cos(2πjt/T).
fn torque(lambda: &[f64], nh: usize, t_end: f64, t: f64, u: &mut [f64]) {
    let p = 2 * nh + 1;
    for (i, ui) in u.iter_mut().enumerate() {
        let c = &lambda[i * p..(i + 1) * p];
        let mut v = c[0] / t_end.sqrt();
        for j in 1..=nh {
            let arg = 2.0 * PI * j as f64 * t / t_end;
            v += (2.0 / t_end).sqrt() * (c[2 * j - 1] * arg.sin() + c[2 * j] * arg.cos());
        }
        *ui = v;
    }
}

/// Fixed-step classical RK4 of the model's fields under those torques.
fn rk4(robot: &ChaplyginRobot, lambda: &[f64], nh: usize, t_end: f64, steps: usize) -> Vec<f64> {
    let (n, m) = (robot.nx(), robot.nu());
    let mut q = vec![0.0; n];
    q[0] = 1.0;
    let (mut f, mut g, mut u) = (vec![0.0; n], vec![0.0; n * m], vec![0.0; m]);
    let mut rhs = |t: f64, q: &[f64]| -> Vec<f64> {
        torque(lambda, nh, t_end, t, &mut u);
        robot.fields(q, &mut f, &mut g);
        (0..n)
            .map(|i| f[i] + (0..m).map(|j| g[i * m + j] * u[j]).sum::<f64>())
            .collect()
    };
    let h = t_end / steps as f64;
    for k in 0..steps {
        let t = k as f64 * h;
        let k1 = rhs(t, &q);
        let y2: Vec<f64> = q.iter().zip(&k1).map(|(y, d)| y + 0.5 * h * d).collect();
        let k2 = rhs(t + 0.5 * h, &y2);
        let y3: Vec<f64> = q.iter().zip(&k2).map(|(y, d)| y + 0.5 * h * d).collect();
        let k3 = rhs(t + 0.5 * h, &y3);
        let y4: Vec<f64> = q.iter().zip(&k3).map(|(y, d)| y + h * d).collect();
        let k4 = rhs(t + h, &y4);
        for i in 0..n {
            q[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    q
}

/// The maneuver error of a final state, computed here from scratch.
fn independent_error(robot: &ChaplyginRobot, q: &[f64], zf: &[f64; 3], xf: &[f64; 2]) -> f64 {
    let n = robot.actuators();
    let z = robot.exponential_coordinates(q, &IDENTITY);
    let mut e: Vec<f64> = (0..3).map(|k| z[k] - zf[k]).collect();
    e.push(q[POS] - xf[0]);
    e.push(q[POS + 1] - xf[1]);
    e.extend_from_slice(&q[SHAPE + n..SHAPE + 2 * n]);
    e.extend_from_slice(&q[OMEGA..OMEGA + 3]);
    e.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[test]
fn exact_planning_reaches_the_paper_maneuvers() {
    for e in examples() {
        let warm = plan_perturbative(&e.robot, &e.opts).expect(e.name);
        for initial in [InitialControl::Perturbative, InitialControl::Auto] {
            let o = ExactOptions {
                initial: initial.clone(),
                ..exact_opts(&e.robot, e.opts.zf, e.opts.xf, warm.horizon)
            };
            let ex = plan_exact(&e.robot, &o, Some(&warm)).expect(e.name);
            let rep = &ex.report;
            assert!(rep.status.is_success(), "{}: {}", e.name, rep.message);
            assert!(
                rep.endpoint_error <= 1e-9,
                "{}: {:e}",
                e.name,
                rep.endpoint_error
            );
            // Independent re-simulation (RK4, 4000 steps per unit of the fastest
            // time scale) of the returned torques: the goal within 1e-9, ω included.
            let steps = if e.robot.is_sphere() { 40_000 } else { 20_000 };
            let q = rk4(&e.robot, &rep.lambda, o.harmonics, o.horizon, steps);
            let err = independent_error(&e.robot, &q, &e.opts.zf, &e.opts.xf);
            assert!(
                err <= 1e-9,
                "{} ({initial:?}): RK4 re-simulation error {err:e}",
                e.name
            );
        }
    }
}

#[test]
fn exact_planning_reaches_random_small_maneuvers() {
    // Deterministic pseudo-random maneuvers (LCG): sphere and top, from a
    // zero-torque start (no warm start) and from the perturbative plan.
    let mut s = 12345u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for trial in 0..4 {
        let sphere_case = trial % 2 == 0;
        let robot = if sphere_case { sphere() } else { top() };
        let zf = if sphere_case {
            [0.01 * next(), 0.01 * next(), 0.01 * next()]
        } else {
            // The top must end at an equilibrium: a rotation about the vertical.
            [0.0, 0.0, 0.1 * next()]
        };
        let xf = [0.003 * next(), 0.003 * next()];
        let popts = PerturbationOptions {
            zf,
            xf,
            omega_v: if sphere_case { 1.0 } else { 5.0 * PI },
            omega_tilde: if sphere_case { 1.0 } else { 20.0 * PI },
            ..Default::default()
        };
        let warm = plan_perturbative(&robot, &popts).expect("plan");
        let o = exact_opts(&robot, zf, xf, warm.horizon);
        let use_warm = trial < 2;
        let o = ExactOptions {
            initial: if use_warm {
                InitialControl::Perturbative
            } else {
                InitialControl::Zero
            },
            ..o
        };
        let ex = plan_exact(&robot, &o, Some(&warm)).expect("exact");
        assert!(
            ex.report.status.is_success() && ex.report.endpoint_error <= 1e-9,
            "trial {trial} (sphere {sphere_case}, warm {use_warm}): {} {:e}",
            ex.report.message,
            ex.report.endpoint_error
        );
        let q = rk4(&robot, &ex.report.lambda, o.harmonics, o.horizon, 20_000);
        let err = independent_error(&robot, &q, &zf, &xf);
        assert!(
            err <= 1e-9,
            "trial {trial}: RK4 re-simulation error {err:e}"
        );
    }
}

/// The plan parameters recomputed here from scratch — M₁₁ written out with
/// nalgebra, A = M₁₁⁻¹M₁₂ by a dense inverse, its Γ-derivatives by central
/// differences, the formulas of §5 — agree with the planner to 1e-6
/// relative (the bar; the design note prints only 4–6 digits).
#[test]
fn plan_amplitudes_match_an_independent_computation() {
    use nalgebra::{Matrix3, Rotation3, Vector3};
    let hat = |v: &Vector3<f64>| v.cross_matrix();
    for e in examples() {
        let p = e.robot.params().clone();
        let nonholonomic_models::chaplygin::Actuators::Rotors { columns, .. } = &p.actuators else {
            panic!("rotors");
        };
        let m12 = Matrix3::from_columns(
            &columns
                .iter()
                .map(|c| Vector3::from(*c))
                .collect::<Vec<_>>(),
        );
        let j = Matrix3::from_fn(|r, c| p.inertia[r][c]);
        let rc = Vector3::from(p.com);
        let (mt, a) = (p.mass, p.radius);
        let conn = |g: &Vector3<f64>| -> Matrix3<f64> {
            let m11 =
                j - mt * a * (hat(&rc) * hat(g) + hat(g) * hat(&rc)) - mt * a * a * hat(g) * hat(g);
            m11.try_inverse().expect("M11 invertible") * m12
        };
        let ge = Vector3::z();
        let ae = conn(&ge);
        let h = 1e-6;
        let da = |i: usize, dir: &Vector3<f64>| -> Vector3<f64> {
            (conn(&(ge + h * dir)).column(i) - conn(&(ge - h * dir)).column(i)) / (2.0 * h)
        };
        let col = |i: usize| -> Vector3<f64> { ae.column(i).into() };
        let pairs = [(0, 1), (0, 2), (1, 2)];
        let pe = Matrix3::from_columns(&pairs.map(|(i, k)| col(i).cross(&col(k))));
        let dae = Matrix3::from_columns(&pairs.map(|(i, k)| {
            col(i).cross(&col(k)) + da(k, &ge.cross(&col(i))) - da(i, &ge.cross(&col(k)))
        }));
        let plan = plan_perturbative(&e.robot, &e.opts).expect(e.name);
        let xt = Vector3::new(-e.opts.xf[1] / a, e.opts.xf[0] / a, plan.x_tilde[2]);
        let zf = Vector3::from(e.opts.zf);
        let istar = pe.try_inverse().expect("Pe invertible") * (xt - zf);
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-300);
        if plan.t1 > 0.0 {
            let nu = istar * e.opts.omega_v.powi(2) / PI;
            let a1 = ((nu[0].powi(2) + nu[1].powi(2)) * nu[0].powi(2)
                / (nu[0].powi(2) + nu[2].powi(2)))
            .powf(0.25);
            let a2 = -nu[0] / a1;
            let want = [a1, a2, nu[2] / a2, -nu[1] / a1];
            let worst = (0..4).map(|k| rel(plan.a[k], want[k])).fold(0.0, f64::max);
            eprintln!("{}: a agrees to {worst:.1e} relative", e.name);
            for k in 0..4 {
                assert!(
                    rel(plan.a[k], want[k]) < 1e-6,
                    "{}: a = {:?}, independent {want:?}",
                    e.name,
                    plan.a
                );
            }
        }
        let z1 = dae * istar;
        let gamma1 = Rotation3::new(z1).transpose() * ge;
        let b = -(e.opts.omega_tilde / (2.0 * PI))
            * conn(&gamma1).try_inverse().expect("A(Γ1) invertible")
            * (zf - z1);
        let worst_b = (0..3).map(|k| rel(plan.b[k], b[k])).fold(0.0, f64::max);
        eprintln!("{}: b agrees to {worst_b:.1e} relative", e.name);
        for k in 0..3 {
            assert!(
                rel(plan.b[k], b[k]) < 1e-6,
                "{}: b = {:?}, independent {b:?}",
                e.name,
                plan.b
            );
        }
    }
}

#[test]
fn sqp_refines_an_exact_sphere_maneuver_to_a_certified_minimum() {
    // The doc example's translation with 4 harmonics (27 torque
    // coefficients, 8 outputs): SQP on the output goal, exact Hessians of
    // the dynamics and of the quaternion-log attitude error.
    let robot = sphere();
    let (zf, xf, horizon) = ([0.0; 3], [-0.0025, 0.0025], 4.0 * PI);
    let mut o = exact_opts(&robot, zf, xf, horizon);
    o.harmonics = 4;
    let plain = plan_exact(&robot, &o, None).expect("plans");
    assert!(plain.report.status.is_success(), "{}", plain.report.message);
    o.planner.refine_energy = true;
    let ex = plan_exact(&robot, &o, None).expect("plans");
    let rep = &ex.report;
    assert!(rep.status.is_success(), "{}", rep.message);
    assert!(rep.endpoint_error <= 1e-10, "{:e}", rep.endpoint_error);
    let f = rep.refinement.as_ref().expect("refined");
    assert_eq!(f.method, RefinementMethod::Sqp, "{}", f.message);
    assert_eq!(f.reduced_hessian_pd, Some(true), "{}", f.message);
    assert!(
        f.kkt_residual <= 1e-9 * f.energy_before.max(1.0),
        "KKT {:e}",
        f.kkt_residual
    );
    assert!(
        rep.control_energy < 0.5 * plain.report.control_energy,
        "{} vs {}",
        rep.control_energy,
        plain.report.control_energy
    );
    let q = rk4(&robot, &rep.lambda, o.harmonics, horizon, 40_000);
    let err = independent_error(&robot, &q, &zf, &xf);
    assert!(err <= 1e-9, "RK4 re-simulation error {err:e}");
    // The Lagrangian Hessians came from the second-order discrete adjoint
    // (JacobianMethod::Auto); the forward second-order sensitivities
    // (27 · 28 / 2 · 15 more states) reach the same certified minimum.
    o.planner.jacobian = nonholonomic::plan::JacobianMethod::Forward;
    let fwd = plan_exact(&robot, &o, None).expect("plans").report;
    let ff = fwd.refinement.as_ref().expect("refined");
    assert_eq!(ff.reduced_hessian_pd, Some(true), "{}", ff.message);
    assert!(
        (fwd.control_energy - rep.control_energy).abs() <= 1e-9 * rep.control_energy,
        "{} vs {}",
        fwd.control_energy,
        rep.control_energy
    );
}

/// The exact planner's Jacobian of its 8 (sphere) or 11 (top) outputs by the
/// discrete adjoint, which `JacobianMethod::Auto` takes there (issue 12),
/// against the forward sensitivities composed with ∂e/∂q, at a nonzero
/// torque; and the plans both methods reach.
#[test]
fn adjoint_output_jacobian_matches_forward_sensitivities() {
    use nonholonomic::plan::{EndpointMap, JacobianMethod};
    use nonholonomic_models::chaplygin::exact::{ManeuverGoal, torque_basis};
    for robot in [sphere(), top()] {
        let horizon = 4.0 * PI;
        let param = torque_basis(&robot, horizon, 8).expect("basis");
        let goal = ManeuverGoal::new(&robot, IDENTITY, [0.006, -0.006, 0.006], [0.0, 0.0]);
        let mut q0 = vec![0.0; robot.nx()];
        q0[0] = 1.0;
        let lambda: Vec<f64> = (0..param.n_params())
            .map(|i| 0.05 * ((i as f64) * 0.77).sin())
            .collect();
        let map = |j| {
            EndpointMap::new(&robot, &param, &q0, IntegratorOptions::default())
                .expect("map")
                .with_jacobian(j)
        };
        let (ka, ja) = map(JacobianMethod::Adjoint)
            .eval_output_jacobian(&lambda, &goal)
            .expect("adjoint");
        let (kf, jf) = map(JacobianMethod::Forward)
            .eval_output_jacobian(&lambda, &goal)
            .expect("forward");
        assert_eq!(ja.shape(), (goal_dim(&robot), param.n_params()));
        assert!(ka.iter().zip(&kf).all(|(a, b)| (a - b).abs() < 1e-10));
        let diff = (&ja - &jf).abs().max();
        assert!(
            diff <= 1e-8 * jf.abs().max(),
            "{diff:e} of {:e}",
            jf.abs().max()
        );

        let plan = |j| {
            let mut o = exact_opts(&robot, [0.006, -0.006, 0.006], [0.0, 0.0], horizon);
            o.initial = InitialControl::Zero;
            o.planner.jacobian = j;
            plan_exact(&robot, &o, None).expect("plan").report
        };
        let (a, f) = (plan(JacobianMethod::Adjoint), plan(JacobianMethod::Forward));
        assert_eq!(
            (a.derivatives.jacobian, f.derivatives.jacobian),
            (
                Some(nonholonomic::plan::DerivativeMethod::Adjoint),
                Some(nonholonomic::plan::DerivativeMethod::Forward)
            )
        );
        assert!(
            a.status.is_success() && f.status.is_success(),
            "{} / {}",
            a.message,
            f.message
        );
        assert!(a.endpoint_error <= 1e-10 && f.endpoint_error <= 1e-10);
        // From the singular zero torque the top's iterations may end at
        // different solutions (4068 against 3863 here); the sphere's agree.
        assert!(
            !robot.is_sphere()
                || (a.control_energy - f.control_energy).abs() <= 1e-6 * f.control_energy,
            "{} vs {}",
            a.control_energy,
            f.control_energy
        );
    }
}

fn goal_dim(robot: &ChaplyginRobot) -> usize {
    5 + robot.actuators() + if robot.is_sphere() { 0 } else { 3 }
}

/// The top's translation from zero torque leaves an error along its Γ·K
/// direction (σ_min/σ_max ≈ 1e-10), where a full pseudoinverse step
/// overshoots: halving the rejected pure step along its own direction
/// before damping converges in 7 iterations (damped steps, which filter
/// that direction out, took 27).
#[test]
fn a_rejected_pure_step_is_backtracked_before_damping() {
    let robot = top();
    let mut o = exact_opts(&robot, [0.0; 3], [-1e-6, 1e-6], 0.5);
    o.initial = InitialControl::Zero;
    let rep = plan_exact(&robot, &o, None).expect("plan").report;
    assert!(rep.status.is_success(), "{}", rep.message);
    assert!(rep.iterations <= 10, "{} iterations", rep.iterations);
    let q = rk4(&robot, &rep.lambda, o.harmonics, o.horizon, 20_000);
    let err = independent_error(&robot, &q, &[0.0; 3], &[-1e-6, 1e-6]);
    assert!(err <= 1e-9, "RK4 re-simulation error {err:e}");
}
