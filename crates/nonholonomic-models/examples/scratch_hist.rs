use nonholonomic_models::chaplygin::exact::{ExactOptions, InitialControl, plan_exact};
use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot};
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sphere = ChaplyginRobot::new(ChaplyginParams::paper_sphere())?;
    let mut tp = ChaplyginParams::paper_top();
    tp.gravity = 0.5;
    let top = ChaplyginRobot::new(tp)?;
    let pert: f64 = std::env::var("PERT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.5);
    for (name, robot, zf, xf, hz) in [
        (
            "sphere rot",
            &sphere,
            [0.006, -0.006, 0.006],
            [0.0, 0.0],
            4.0 * std::f64::consts::PI,
        ),
        (
            "sphere tr",
            &sphere,
            [0.0; 3],
            [-0.0025, 0.0025],
            4.0 * std::f64::consts::PI,
        ),
        ("top rot", &top, [0.0, 0.0, 0.1], [0.0, 0.0], 0.1),
        ("top tr", &top, [0.0; 3], [-1e-6, 1e-6], 0.5),
    ] {
        let mut opts = ExactOptions {
            initial: InitialControl::Zero,
            ..ExactOptions::new(robot, zf, xf, hz)
        };
        opts.planner.perturbation = pert;
        let t0 = std::time::Instant::now();
        let ex = plan_exact(robot, &opts, None)?;
        let te = t0.elapsed().as_secs_f64() * 1e3;
        println!(
            "{name}: {:?} {} it {:.1} ms E {:.6} singular {:?}",
            ex.report.status,
            ex.report.iterations,
            te,
            ex.report.control_energy,
            ex.report.singular_start
        );
        for h in &ex.report.history {
            println!(
                "   e {:.3e} ratio {:.2e} step {:.3e} mu {:.1e}",
                h.error, h.sigma_ratio, h.step_norm, h.damping
            );
        }
    }
    Ok(())
}
