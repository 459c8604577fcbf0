//! The paper's four Chaplygin maneuvers (Shen, Schneider, Bloch 2008, Sec. 6)
//! planned both ways: the perturbative two-stage planner (errors O(ε²)) and
//! exact planning on the full dynamics (Jacobian pseudoinverse on Fourier
//! torques, warm-started from the perturbative plan), side by side with the
//! paper's printed results.
//!
//! ```text
//! cargo run --release -p nonholonomic-models --example chaplygin_maneuvers
//! ```

use std::f64::consts::PI;
use std::time::Instant;

use nonholonomic::sim::IntegratorOptions;
use nonholonomic_models::chaplygin::exact::{ExactOptions, InitialControl, plan_exact};
use nonholonomic_models::chaplygin::perturbation::{
    PerturbationOptions, maneuver_result, plan_perturbative, simulate_plan,
};
use nonholonomic_models::chaplygin::{ChaplyginParams, ChaplyginRobot};

struct Case {
    name: &'static str,
    top: bool,
    opts: PerturbationOptions,
    paper: &'static str,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sphere = ChaplyginRobot::new(ChaplyginParams::paper_sphere())?;
    let mut tp = ChaplyginParams::paper_top();
    tp.gravity = 0.5; // m_T g = 1, what the paper's top numbers need (design note §7.3)
    let top = ChaplyginRobot::new(tp)?;
    let cases = [
        Case {
            name: "sphere rotation",
            top: false,
            opts: PerturbationOptions {
                zf: [0.006, -0.006, 0.006],
                x_tilde_3: Some(0.0),
                k: [4, 3, 2, 2],
                ..Default::default()
            },
            paper: "z (0.0061, -0.0061, 0.0057), x 1e-3(-0.1365, -0.9076), |w| 1.212e-5, |rdot| 8.254e-5",
        },
        Case {
            name: "sphere translation",
            top: false,
            opts: PerturbationOptions {
                xf: [-0.0025, 0.0025],
                x_tilde_3: Some(-0.00075),
                k: [2, 3, 4, 4],
                ..Default::default()
            },
            paper: "z 1e-3(0.0768, -0.1041, -0.0437), x (-0.0027, 0.0022), |w| 6.098e-6, |rdot| 4.45e-5",
        },
        Case {
            name: "top rotation",
            top: true,
            opts: PerturbationOptions {
                zf: [0.0, 0.0, 0.1],
                omega_tilde: 20.0 * PI,
                ..Default::default()
            },
            paper: "z (0.00, 0.00, 0.10), x 1e-17(-0.1043, -0.0129), |w| 1.484e-14, |rdot| 6.177e-14",
        },
        Case {
            name: "top translation",
            top: true,
            opts: PerturbationOptions {
                xf: [-1e-6, 1e-6],
                x_tilde_3: Some(-7e-7),
                omega_v: 5.0 * PI,
                omega_tilde: 20.0 * PI,
                ..Default::default()
            },
            paper: "z 1e-7(0.2927, 0.0919, -0.040), x 1e-5(-0.1001, -0.0976 [sign typo]), |w| 8.489e-8, |rdot| 5.286e-7",
        },
    ];
    let integ = IntegratorOptions {
        rtol: 1e-11,
        atol: 1e-14,
        max_steps: 200_000,
    };
    let start = [1.0, 0.0, 0.0, 0.0];
    println!(
        "| maneuver | method | z(T) | x(T) | ‖ω(T)‖∞ | ‖ṙ(T)‖∞ | error | energy ∫|u|² | time |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for c in &cases {
        let robot = if c.top { &top } else { &sphere };
        let t0 = Instant::now();
        let plan = plan_perturbative(robot, &c.opts)?;
        let tr = simulate_plan(robot, &plan, &start, 2000, &integ)?;
        let r = maneuver_result(robot, &tr, &start, &c.opts.zf, &c.opts.xf, &tr.u);
        let tp = t0.elapsed().as_secs_f64() * 1e3;
        println!("| {} | paper (printed) | {} | | | | | | |", c.name, c.paper);
        println!(
            "| {} | perturbative | ({:.4e}, {:.4e}, {:.4e}) | ({:.4e}, {:.4e}) | {:.4e} | {:.4e} | {:.2e} | {:.4e} | {:.1} ms |",
            c.name,
            r.z_final[0],
            r.z_final[1],
            r.z_final[2],
            r.x_final[0],
            r.x_final[1],
            r.omega_final_inf,
            r.rdot_final_inf,
            r.output_error,
            r.control_energy,
            tp
        );
        for warm in [true, false] {
            let t0 = Instant::now();
            let opts = ExactOptions {
                initial: if warm {
                    InitialControl::Perturbative
                } else {
                    InitialControl::Zero
                },
                ..ExactOptions::new(robot, c.opts.zf, c.opts.xf, plan.horizon)
            };
            let ex = plan_exact(robot, &opts, Some(&plan))?;
            let te = t0.elapsed().as_secs_f64() * 1e3;
            let q = &ex.report.final_state;
            let z = robot.exponential_coordinates(q, &start);
            let n = robot.actuators();
            let inf = |s: &[f64]| s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            println!(
                "| {} | exact, {} ({:?}, {} it.) | ({:.4e}, {:.4e}, {:.4e}) | ({:.4e}, {:.4e}) | {:.1e} | {:.1e} | {:.1e} | {:.4e} | {:.1} ms |",
                c.name,
                if warm { "warm start" } else { "zero start" },
                ex.report.status,
                ex.report.iterations,
                z[0],
                z[1],
                z[2],
                q[4],
                q[5],
                inf(&q[6..9]),
                inf(&q[9 + n..9 + 2 * n]),
                ex.report.endpoint_error,
                ex.report.control_energy,
                te
            );
        }
    }
    println!(
        "\nerror: perturbative = |(z − zf, x − xf, ω, ṙ)(T)| (2-norm); exact = the planner's output error (verified at rtol 1e-14)."
    );
    println!(
        "time: perturbative = plan + one simulation (2000 samples); exact = the whole Newton iteration incl. the warm start\n(warm start: the perturbative plan projected on the basis; zero start: zero torque, perturbed when singular)."
    );
    Ok(())
}
