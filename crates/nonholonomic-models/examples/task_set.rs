//! Plan every built-in task and print a table of the outcomes.
//!
//! `cargo run --release -p nonholonomic-models --example task_set [src]`
//! (`src`: the SRC tasks T01–T12 only; `NH_REPEATS=n` sets the timed repetitions).

use std::time::Instant;

use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{PlannerOptions, plan};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry::{build, reference_tasks, src_tasks};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "{:<20} {:>10} {:>5} {:>10} {:>10} {:>10} {:>12}",
        "task", "status", "it", "error", "energy", "ms", "E refined"
    );
    let mut all = Vec::new();
    // Timed repetitions per task (median reported); NH_REPEATS overrides 31.
    let repeats: usize = std::env::var("NH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(31)
        .max(1);
    let src_only = std::env::args().nth(1).is_some_and(|a| a == "src");
    let reference = if src_only {
        Vec::new()
    } else {
        reference_tasks()
    };
    for bt in src_tasks().into_iter().chain(reference) {
        let m = build(&bt.model, &bt.params)?;
        let p = Parametrization::new(
            BasisSpec::Fourier { harmonics: 2 }.build(bt.task.horizon)?,
            m.nu(),
        );
        // Median of warm runs.
        let mut times = Vec::new();
        let mut r = plan(&m, &bt.task, &p, &PlannerOptions::default())?;
        for _ in 0..repeats {
            let start = Instant::now();
            r = plan(&m, &bt.task, &p, &PlannerOptions::default())?;
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        let ms = times[times.len() / 2];
        let refine = PlannerOptions {
            refine_energy: true,
            ..PlannerOptions::default()
        };
        let refined = plan(&m, &bt.task, &p, &refine)?;
        let e_refined = if refined.status.is_success() {
            format!("{:.4}", refined.control_energy)
        } else {
            format!("{:?}", refined.status)
        };
        println!(
            "{:<20} {:>10} {:>5} {:>10.2e} {:>10.4} {:>10.3} {:>12}",
            bt.task.name,
            format!("{:?}", r.status),
            r.iterations,
            r.endpoint_error,
            r.control_energy,
            ms,
            e_refined
        );
        all.push(ms);
    }
    println!("median of the SRC tasks T01-T12: {:.3} ms", {
        let mut src: Vec<f64> = all.clone();
        src.truncate(12);
        src.sort_by(f64::total_cmp);
        (src[5] + src[6]) / 2.0
    });
    Ok(())
}
