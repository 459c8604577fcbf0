use nonholonomic::sim::IntegratorOptions;
use nonholonomic_models::chaplygin::perturbation::*;
use nonholonomic_models::chaplygin::*;
fn main() {
    if std::env::args().any(|a| a == "exact") {
        exact_demo();
        return;
    }
    let sphere = ChaplyginRobot::new(ChaplyginParams::paper_sphere()).unwrap();
    let mut tp = ChaplyginParams::paper_top();
    tp.gravity = 0.5;
    let top = ChaplyginRobot::new(tp).unwrap();
    let cases = [
        (
            "sphere rot",
            &sphere,
            PerturbationOptions {
                zf: [0.006, -0.006, 0.006],
                x_tilde_3: Some(0.0),
                k: [4, 3, 2, 2],
                ..Default::default()
            },
        ),
        (
            "sphere trans",
            &sphere,
            PerturbationOptions {
                xf: [-0.0025, 0.0025],
                x_tilde_3: Some(-0.00075),
                k: [2, 3, 4, 4],
                ..Default::default()
            },
        ),
        (
            "top rot",
            &top,
            PerturbationOptions {
                zf: [0.0, 0.0, 0.1],
                x_tilde_3: None,
                omega_tilde: 20.0 * std::f64::consts::PI,
                ..Default::default()
            },
        ),
        (
            "top trans",
            &top,
            PerturbationOptions {
                xf: [-1e-6, 1e-6],
                x_tilde_3: Some(-7e-7),
                omega_v: 5.0 * std::f64::consts::PI,
                omega_tilde: 20.0 * std::f64::consts::PI,
                ..Default::default()
            },
        ),
    ];
    let opts = IntegratorOptions {
        rtol: 1e-11,
        atol: 1e-14,
        max_steps: 200000,
    };
    for (name, rob, o) in cases {
        let p = plan_perturbative(rob, &o).unwrap();
        println!(
            "{name}: a {:?} b {:?} xt {:?} T {} t1 {} perm {:?}",
            p.a, p.b, p.x_tilde, p.horizon, p.t1, p.relabel
        );
        let tr = simulate_plan(rob, &p, &o.start, 400, &opts).unwrap();
        let r = maneuver_result(rob, &tr, &o.start, &o.zf, &o.xf, &tr.u);
        println!(
            "   z {:?} x {:?} w {:.4e} rd {:.4e} E {:.4e}",
            r.z_final, r.x_final, r.omega_final_inf, r.rdot_final_inf, r.control_energy
        );
    }
}
pub fn exact_demo() {
    use nonholonomic::plan::PlannerOptions;
    use nonholonomic_models::chaplygin::exact::*;
    let sphere = ChaplyginRobot::new(ChaplyginParams::paper_sphere()).unwrap();
    let mut tp = ChaplyginParams::paper_top();
    tp.gravity = 0.5;
    let top = ChaplyginRobot::new(tp).unwrap();
    let cases = [
        (
            "sphere rot",
            &sphere,
            PerturbationOptions {
                zf: [0.006, -0.006, 0.006],
                x_tilde_3: Some(0.0),
                k: [4, 3, 2, 2],
                ..Default::default()
            },
        ),
        (
            "sphere trans",
            &sphere,
            PerturbationOptions {
                xf: [-0.0025, 0.0025],
                x_tilde_3: Some(-0.00075),
                k: [2, 3, 4, 4],
                ..Default::default()
            },
        ),
        (
            "top rot",
            &top,
            PerturbationOptions {
                zf: [0.0, 0.0, 0.1],
                x_tilde_3: None,
                omega_tilde: 20.0 * std::f64::consts::PI,
                ..Default::default()
            },
        ),
        (
            "top trans",
            &top,
            PerturbationOptions {
                xf: [-1e-6, 1e-6],
                x_tilde_3: Some(-7e-7),
                omega_v: 5.0 * std::f64::consts::PI,
                omega_tilde: 20.0 * std::f64::consts::PI,
                ..Default::default()
            },
        ),
    ];
    for (name, rob, o) in cases {
        let p = plan_perturbative(rob, &o).unwrap();
        for nh in [4usize, 8] {
            let t0 = std::time::Instant::now();
            let ex = plan_exact(
                rob,
                &ExactOptions {
                    zf: o.zf,
                    xf: o.xf,
                    start: o.start,
                    horizon: p.horizon,
                    harmonics: nh,
                    planner: PlannerOptions {
                        singular_tol: if rob.is_sphere() { 1e-6 } else { 1e-12 },
                        perturbation: std::env::var("PERT")
                            .ok()
                            .and_then(|v| v.parse().ok())
                            .unwrap_or(0.5),
                        refine_energy: std::env::var("REFINE").is_ok(),
                        ..PlannerOptions::default()
                    },
                },
                Some(&p),
            )
            .unwrap();
            let r = &ex.report;
            println!(
                "{name} nh {nh}: {:?} it {} err {:.3e} E {:.4e} smin {:.2e} smax {:.2e} {:?} {:.1} ms {}",
                r.status,
                r.iterations,
                r.endpoint_error,
                r.control_energy,
                r.sigma_min,
                r.sigma_max,
                r.singular_start.as_ref().map(|s| s.sigma_ratio),
                t0.elapsed().as_secs_f64() * 1e3,
                r.message
            );
        }
    }
}
