//! Minimum-energy refinement (`refine_energy`) of exact Chaplygin sphere
//! maneuvers (a small translation, and the paper's sphere rotation from the
//! `Auto` start): energies before and after, the method (SQP or the
//! feasible-path fallback), its iterations and KKT residual, and the time.
//!
//! `cargo run --release -p nonholonomic-models --example chaplygin_refine [harmonics] [top]`
//! (`top`: also the paper's top rotation)

use std::time::Instant;

use nonholonomic_models::chaplygin::exact::{ExactOptions, plan_exact};
use nonholonomic_models::chaplygin::perturbation::{PerturbationOptions, plan_perturbative};
use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let harmonics: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(8);
    let sphere = ChaplyginRobot::new(ChaplyginParams::paper_sphere())?;
    let rotation = PerturbationOptions {
        zf: [0.006, -0.006, 0.006],
        x_tilde_3: Some(0.0),
        k: [4, 3, 2, 2],
        ..Default::default()
    };
    let warm = plan_perturbative(&sphere, &rotation)?;
    let cases = [
        (
            "sphere translation",
            [0.0; 3],
            [-0.0025, 0.0025],
            4.0 * std::f64::consts::PI,
            None,
        ),
        (
            "sphere rotation (paper)",
            rotation.zf,
            rotation.xf,
            warm.horizon,
            Some(&warm),
        ),
    ];
    let mut tp = ChaplyginParams::paper_top();
    tp.gravity = 0.5; // m_T g = 1 (design note §7.3)
    let top = ChaplyginRobot::new(tp)?;
    let top_rotation = PerturbationOptions {
        zf: [0.0, 0.0, 0.1],
        omega_tilde: 20.0 * std::f64::consts::PI,
        ..Default::default()
    };
    let top_warm = plan_perturbative(&top, &top_rotation)?;
    let with_top = std::env::args().any(|a| a == "top");
    let top_case = (
        "top rotation (paper)",
        top_rotation.zf,
        top_rotation.xf,
        top_warm.horizon,
        Some(&top_warm),
    );
    let robots = [&sphere, &sphere, &top];
    let all = [cases[0], cases[1], top_case];
    for (i, (name, zf, xf, horizon, warm)) in all.into_iter().enumerate() {
        if i == 2 && !with_top {
            continue;
        }
        let sphere = robots[i];
        let mut opts = ExactOptions::new(sphere, zf, xf, horizon);
        opts.harmonics = harmonics;
        let start = Instant::now();
        let plain = plan_exact(sphere, &opts, warm)?;
        let t_plain = start.elapsed().as_secs_f64();
        opts.planner.refine_energy = true;
        let start = Instant::now();
        let refined = plan_exact(sphere, &opts, warm)?;
        let t_refined = start.elapsed().as_secs_f64();
        println!(
            "{name}, {harmonics} harmonics: plan {:?} {:.3} s, energy {:.6e}",
            plain.report.status, t_plain, plain.report.control_energy
        );
        println!(
            "  refined: {:?} {:.3} s, energy {:.6e}, error {:.1e}",
            refined.report.status,
            t_refined,
            refined.report.control_energy,
            refined.report.endpoint_error
        );
        if let Some(f) = &refined.report.refinement {
            println!(
                "  {:?}: {} iterations, KKT {:.1e}, reduced Hessian PD {:?}\n  {}",
                f.method, f.iterations, f.kkt_residual, f.reduced_hessian_pd, f.message
            );
        }
    }
    Ok(())
}
