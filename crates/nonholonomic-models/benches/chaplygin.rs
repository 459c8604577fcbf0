//! The Chaplygin sphere/top (design note chaplygin.md): one simulation of the
//! paper's sphere rotation maneuver (T = 4π) with its perturbative plan and
//! with fixed Fourier torques, and one exact plan of the sphere rotation and
//! of the top translation (m_T g = 1).
//!
//! `taskset -c 0 cargo bench -p nonholonomic-models --bench chaplygin -- --warm-up-time 1 --measurement-time 3`
//!
//! Divide a `sim/*` median by T = 4π ≈ 12.566 for the time per simulated
//! second. `sim/endpoint_fourier` integrates the torques of the exact plan
//! (8 harmonics per rotor) open loop; bench/peers/chaplygin.py times SciPy's
//! solve_ivp on the same torques. `jacobian/*` is one evaluation of the
//! sphere rotation's output Jacobian (8 × 51) at those torques, by forward
//! sensitivities and by the discrete adjoint (`JacobianMethod`).

use std::f64::consts::PI;

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use nonholonomic::sim::{IntegratorOptions, Mode, endpoint, flow};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::chaplygin::exact::{
    ExactOptions, InitialControl, plan_exact, torque_basis,
};
use nonholonomic_models::chaplygin::perturbation::{
    PerturbationOptions, PerturbativePlan, plan_perturbative, simulate_plan,
};
use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot};

const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 0.0];
const HARMONICS: usize = 8;

fn sphere() -> ChaplyginRobot {
    ChaplyginRobot::new(ChaplyginParams::paper_sphere()).expect("paper sphere")
}

/// The paper's top with m_T g = 1 (design note §7.3).
fn top() -> ChaplyginRobot {
    let mut p = ChaplyginParams::paper_top();
    p.gravity = 0.5;
    ChaplyginRobot::new(p).expect("paper top")
}

/// The paper's sphere rotation: zf = (0.006, −0.006, 0.006), x̃₃ = 0, T = 4π.
fn sphere_rotation() -> PerturbationOptions {
    PerturbationOptions {
        zf: [0.006, -0.006, 0.006],
        x_tilde_3: Some(0.0),
        k: [4, 3, 2, 2],
        ..Default::default()
    }
}

/// The paper's top translation: xf = (−1e-6, 1e-6), x̃₃ = −7e-7, T = 0.5.
fn top_translation() -> PerturbationOptions {
    PerturbationOptions {
        xf: [-1e-6, 1e-6],
        x_tilde_3: Some(-7e-7),
        omega_v: 5.0 * PI,
        omega_tilde: 20.0 * PI,
        ..Default::default()
    }
}

/// rtol 1e-10, atol 1e-12: the simulation tolerances of the issue.
fn sim_tol() -> IntegratorOptions {
    IntegratorOptions {
        rtol: 1e-10,
        atol: 1e-12,
        max_steps: 200_000,
    }
}

/// Exact-planning options: the defaults, warm-started from the perturbative plan.
fn exact_opts(
    robot: &ChaplyginRobot,
    m: &PerturbationOptions,
    warm: &PerturbativePlan,
) -> ExactOptions {
    ExactOptions {
        initial: InitialControl::Perturbative,
        harmonics: HARMONICS,
        ..ExactOptions::new(robot, m.zf, m.xf, warm.horizon)
    }
}

fn simulation(c: &mut Criterion) {
    let robot = sphere();
    let m = sphere_rotation();
    let plan = plan_perturbative(&robot, &m).expect("perturbative plan");
    let tol = sim_tol();
    // The exact plan's torques, fixed: pure open-loop torque integration.
    let ex = plan_exact(&robot, &exact_opts(&robot, &m, &plan), Some(&plan)).expect("exact plan");
    assert!(ex.report.status.is_success(), "{}", ex.report.message);
    let param = torque_basis(&robot, plan.horizon, HARMONICS).expect("basis");
    let lambda = ex.report.lambda.clone();
    let mut q0 = vec![0.0; robot.nx()];
    q0[0] = 1.0;
    let evals = flow(&robot, &param, &lambda, &q0, Mode::State, &tol)
        .expect("flow")
        .evaluations;
    eprintln!(
        "chaplygin sim: T = {:.6}, endpoint_fourier uses {evals} right-hand-side evaluations",
        plan.horizon
    );

    let mut group = c.benchmark_group("sim");
    group.sample_size(20);
    group.bench_function("simulate_plan_sphere_rotation", |b| {
        b.iter(|| {
            simulate_plan(black_box(&robot), black_box(&plan), &IDENTITY, 1, &tol).expect("sim")
        });
    });
    group.bench_function("endpoint_fourier_sphere_rotation", |b| {
        b.iter(|| endpoint(black_box(&robot), &param, black_box(&lambda), &q0, &tol).expect("sim"));
    });
    group.finish();
}

fn exact_planning(c: &mut Criterion) {
    let mut group = c.benchmark_group("plan_exact");
    group.sample_size(10);
    for (name, robot, m) in [
        ("sphere_rotation", sphere(), sphere_rotation()),
        ("top_translation", top(), top_translation()),
    ] {
        let warm = plan_perturbative(&robot, &m).expect("perturbative plan");
        let o = exact_opts(&robot, &m, &warm);
        let ex = plan_exact(&robot, &o, Some(&warm)).expect("exact plan");
        assert!(
            ex.report.status.is_success(),
            "{name}: {}",
            ex.report.message
        );
        eprintln!(
            "chaplygin plan_exact {name}: {} iterations, endpoint error {:.2e}",
            ex.report.iterations, ex.report.endpoint_error
        );
        group.bench_function(name, |b| {
            b.iter(|| plan_exact(black_box(&robot), &o, Some(&warm)).expect("exact plan"));
        });
    }
    group.finish();
}

fn output_jacobian(c: &mut Criterion) {
    use nonholonomic::plan::{EndpointMap, JacobianMethod};
    use nonholonomic_models::chaplygin::exact::ManeuverGoal;
    let robot = sphere();
    let m = sphere_rotation();
    let plan = plan_perturbative(&robot, &m).expect("perturbative plan");
    let ex = plan_exact(&robot, &exact_opts(&robot, &m, &plan), Some(&plan)).expect("exact plan");
    let param = torque_basis(&robot, plan.horizon, HARMONICS).expect("basis");
    let goal = ManeuverGoal::new(&robot, IDENTITY, m.zf, m.xf);
    let mut q0 = vec![0.0; robot.nx()];
    q0[0] = 1.0;
    let mut group = c.benchmark_group("jacobian");
    group.sample_size(20);
    for (name, method) in [
        ("forward", JacobianMethod::Forward),
        ("adjoint", JacobianMethod::Adjoint),
    ] {
        let map = EndpointMap::new(&robot, &param, &q0, IntegratorOptions::default())
            .expect("map")
            .with_jacobian(method);
        group.bench_function(name, |b| {
            b.iter(|| {
                map.eval_output_jacobian(black_box(&ex.report.lambda), &goal)
                    .expect("jacobian")
            });
        });
    }
    group.finish();
}

criterion_group!(benches, simulation, exact_planning, output_jacobian);
criterion_main!(benches);
