//! The minimum-energy refinement (`refine_energy`, SQP with the exact
//! Lagrangian Hessian, issue 12) on every built-in task: energies before and
//! after, iterations, KKT residual, whether the reduced Hessian is positive
//! definite, and the median time of a full refined plan.
//!
//! `cargo run --release -p nonholonomic-models --example energy_table [src] [nh]`
//! (`NH_REPEATS=n` sets the timed repetitions, default 5).

use std::time::Instant;

use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{PlannerOptions, plan};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry::{build, reference_tasks, src_tasks};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let src_only = args.iter().any(|a| a == "src");
    let nh: usize = args
        .iter()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(2);
    let repeats: usize = std::env::var("NH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5)
        .max(1);
    println!(
        "{:<18} {:>10} {:>11} {:>11} {:>4} {:>9} {:>5} {:>9} {:>13} {:>9} {:>9}",
        "task",
        "status",
        "E pinv",
        "E refined",
        "it",
        "KKT",
        "PD",
        "error",
        "method",
        "ms",
        "ms pinv"
    );
    let reference = if src_only {
        Vec::new()
    } else {
        reference_tasks()
    };
    let only = std::env::var("NH_TASK").ok();
    for bt in src_tasks().into_iter().chain(reference) {
        if only
            .as_ref()
            .is_some_and(|o| !o.split(',').any(|t| t == bt.task.name))
        {
            continue;
        }
        let m = build(&bt.model, &bt.params)?;
        let p = Parametrization::new(
            BasisSpec::Fourier { harmonics: nh }.build(bt.task.horizon)?,
            m.nu(),
        );
        let opts = PlannerOptions {
            refine_energy: true,
            ..PlannerOptions::default()
        };
        let mut times = Vec::new();
        let mut r = plan(&m, &bt.task, &p, &opts)?;
        for _ in 0..repeats {
            let start = Instant::now();
            r = plan(&m, &bt.task, &p, &opts)?;
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        let ms = times[times.len() / 2];
        let mut plain = Vec::new();
        let mut pinv = plan(&m, &bt.task, &p, &PlannerOptions::default())?;
        for _ in 0..repeats {
            let start = Instant::now();
            pinv = plan(&m, &bt.task, &p, &PlannerOptions::default())?;
            plain.push(start.elapsed().as_secs_f64() * 1e3);
        }
        plain.sort_by(f64::total_cmp);
        let ms_plain = plain[plain.len() / 2];
        let (e0, e1, it, kkt, pd, method) = match &r.refinement {
            // The pseudoinverse plan's own energy: the refinement starts
            // from an iterate the Newton loop handed over before it had
            // converged (`EnergyRefinement::energy_before`).
            Some(f) => (
                pinv.control_energy,
                f.energy_after,
                f.iterations,
                f.kkt_residual,
                f.reduced_hessian_pd
                    .map_or("-".to_string(), |b| b.to_string()),
                format!("{:?}", f.method),
            ),
            None => (f64::NAN, f64::NAN, 0, f64::NAN, "-".into(), "-".into()),
        };
        println!(
            "{:<18} {:>10} {:>11.6} {:>11.6} {:>4} {:>9.1e} {:>5} {:>9.1e} {:>13} {:>9.3} {:>9.3}",
            bt.task.name,
            r.status.as_str(),
            e0,
            e1,
            it,
            kkt,
            pd,
            r.endpoint_error,
            method,
            ms,
            ms_plain
        );
        if std::env::var("NH_VERBOSE").is_ok()
            && let Some(f) = &r.refinement
        {
            println!("    {}", f.message);
            for l in &f.log {
                println!(
                    "    E {:.9} |c| {:.1e} kkt {:.1e} lmin {:.2e} shift {:.1e} rho {:.1e} |d| {:.1e} a {} soc {}",
                    l.energy,
                    l.constraint_violation,
                    l.kkt_residual,
                    l.reduced_hessian_min_eigenvalue,
                    l.hessian_shift,
                    l.penalty,
                    l.step_norm,
                    l.step_length,
                    l.second_order_correction
                );
            }
        }
    }
    Ok(())
}
