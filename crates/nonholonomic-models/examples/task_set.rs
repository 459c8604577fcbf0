//! Plan every built-in task and print a table of the outcomes.
//!
//! `cargo run --release -p nonholonomic-models --example task_set`

use std::time::Instant;

use nonholonomic::param::{BasisSpec, Parametrization};
use nonholonomic::plan::{PlannerOptions, plan};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::registry::{build, reference_tasks, src_tasks};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "{:<20} {:>10} {:>5} {:>10} {:>10} {:>10}",
        "task", "status", "it", "error", "energy", "ms"
    );
    for bt in src_tasks().into_iter().chain(reference_tasks()) {
        let m = build(bt.model, &bt.params)?;
        let p = Parametrization::new(
            BasisSpec::Fourier { harmonics: 2 }.build(bt.task.horizon)?,
            m.nu(),
        );
        let start = Instant::now();
        let r = plan(&m, &bt.task, &p, &PlannerOptions::default())?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        println!(
            "{:<20} {:>10} {:>5} {:>10.2e} {:>10.4} {:>10.3}",
            bt.task.name,
            format!("{:?}", r.status),
            r.iterations,
            r.endpoint_error,
            r.control_energy,
            ms
        );
    }
    Ok(())
}
