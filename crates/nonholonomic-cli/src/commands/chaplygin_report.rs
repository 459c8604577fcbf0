//! `nonholonomic report --model chaplygin-*`: one self-contained HTML page
//! with a maneuver planned both ways — the perturbative planner of Sec. 6
//! and exact planning on the full dynamics — side by side, their
//! time responses, the animation of the exact plan and the command.

use std::fmt::Write as _;
use std::time::Instant;

use anyhow::{Context, Result};
use nonholonomic::sim::{self, Trajectory};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::chaplygin::exact::{ExactOptions, plan_exact, torque_basis};
use nonholonomic_models::chaplygin::perturbation::{
    ManeuverResult, maneuver_result, plan_perturbative, simulate_plan,
};

use super::legacy::resolve_model;
use super::legacy::{initial_from, integrator, maneuver, robot, write_outputs};
use super::report::vec_str;
use crate::Outcome;
use crate::args::ReportArgs;
use nonholonomic_viz::Page;

/// One column of the results table.
struct Column {
    name: String,
    result: ManeuverResult,
    energy: f64,
    extra: String,
    wall_ms: f64,
}

pub fn run(a: &ReportArgs) -> Result<Outcome> {
    let name = a.model.clone().unwrap_or_default();
    let resolved = resolve_model(&name, &[], &a.params)?;
    let robot = robot(&resolved)?;
    let m = maneuver(&a.maneuver, robot)?;
    let integ = integrator(1e-12)?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create the folder '{}'", a.output.display()))?;
    let goal = Some((&m.zf, &m.xf));
    let mut columns = Vec::new();
    let mut images = Vec::new();
    // The perturbative plan (three rotors only).
    let three_rotors = robot.has_rotors() && robot.actuators() == 3;
    let clock = Instant::now();
    let perturbative = if three_rotors {
        Some(plan_perturbative(robot, &m)?)
    } else {
        None
    };
    if let Some(p) = &perturbative {
        let tr = simulate_plan(robot, p, &m.start, 400, &integ)?;
        let wall_ms = clock.elapsed().as_secs_f64() * 1e3;
        let r = maneuver_result(robot, &tr, &m.start, &m.zf, &m.xf, &tr.u);
        let path = a.output.join("perturbative.png");
        write_outputs(
            robot,
            &tr,
            format!("{name} — perturbative plan"),
            goal,
            None,
            Some(&path),
        )?;
        images.push(("perturbative plan (Sec. 6)", path));
        columns.push(Column {
            name: "perturbative (Sec. 6)".into(),
            energy: r.control_energy,
            result: r,
            extra: format!(
                "a = {}, b = {}, x̃ = {}, k = {:?}, ω_v = {:.6}, ω̃ = {:.6}",
                vec_str(&p.a),
                vec_str(&p.b),
                vec_str(&p.x_tilde),
                p.k,
                p.omega_v,
                p.omega_tilde
            ),
            wall_ms,
        });
    }
    // The exact plan.
    let horizon = perturbative
        .as_ref()
        .map_or(4.0 * std::f64::consts::PI, |p| p.horizon);
    let mut opts = ExactOptions::new(robot, m.zf, m.xf, horizon);
    opts.start = m.start;
    opts.harmonics = a.harmonics.unwrap_or(8);
    opts.initial = initial_from(a.maneuver.initial);
    let clock = Instant::now();
    let ex = plan_exact(robot, &opts, perturbative.as_ref())?;
    let wall_ms = clock.elapsed().as_secs_f64() * 1e3;
    let param = torque_basis(robot, horizon, opts.harmonics)?;
    let mut q0 = vec![0.0; robot.nx()];
    q0[..4].copy_from_slice(&m.start);
    let simulate = |samples: usize| -> Result<Trajectory> {
        sim::simulate(
            robot,
            &param,
            &ex.report.lambda,
            &q0,
            samples,
            &integ.tightened(1e-2),
        )
        .context("cannot simulate the exact plan")
    };
    let tr = simulate(400)?;
    let r = maneuver_result(robot, &tr, &m.start, &m.zf, &m.xf, &tr.u);
    let path = a.output.join("exact.png");
    write_outputs(
        robot,
        &tr,
        format!("{name} — exact plan"),
        goal,
        None,
        Some(&path),
    )?;
    images.push((
        "exact plan (Jacobian pseudoinverse on the full dynamics)",
        path,
    ));
    columns.push(Column {
        name: format!("exact ({:?}, start: {})", ex.report.status, ex.initial),
        energy: ex.report.control_energy,
        result: r,
        extra: format!(
            "{} iterations, output error {:.3e}, {} Fourier harmonics per torque",
            ex.report.iterations, ex.report.endpoint_error, opts.harmonics
        ),
        wall_ms,
    });
    let anim = a.output.join("animation.gif");
    super::animate::write_animation(
        &resolved.model,
        &simulate(47)?,
        &format!("{name} — exact plan"),
        &anim,
    )?;
    let html = page_body(
        a, &resolved, &m.zf, &m.xf, horizon, &columns, &images, &anim,
    )?;
    let page = a.output.join("index.html");
    html.write(&page)?;
    println!(
        "wrote {} (exact plan {:?}, error {:.2e})",
        page.display(),
        ex.report.status,
        ex.report.endpoint_error
    );
    Ok(if ex.report.status.is_success() {
        Outcome::Success
    } else {
        Outcome::NotConverged
    })
}

#[allow(clippy::too_many_arguments)]
fn page_body(
    a: &ReportArgs,
    resolved: &super::legacy::Resolved,
    zf: &[f64; 3],
    xf: &[f64; 2],
    horizon: f64,
    columns: &[Column],
    images: &[(&str, std::path::PathBuf)],
    anim: &std::path::Path,
) -> Result<Page> {
    let params: Vec<String> = resolved
        .params
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let params = if params.is_empty() {
        "default parameters".to_string()
    } else {
        params.join(", ")
    };
    let short = |v: &[f64]| {
        let items: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
        format!("({})", items.join(", "))
    };
    let mut b = Page::new(format!("nonholonomic report: {}", resolved.name));
    b.heading(1, &format!("Maneuver of {}", resolved.name))
        .heading(2, "Maneuver")
        .table(&[
            ("model", format!("{} ({params})", resolved.name)),
            ("from", "rest, R = I, x = 0".to_string()),
            (
                "to",
                format!("rest, z = log(R(0)ᵀR) = {}, x = {}", short(zf), short(xf)),
            ),
            ("horizon", format!("{horizon:.6} s")),
        ])
        .heading(2, "Results");
    type Cell = fn(&Column) -> String;
    let rows: [(&str, Cell); 8] = [
        ("z(T)", |c| vec_str(&c.result.z_final)),
        ("x(T)", |c| {
            format!("({:.6e}, {:.6e})", c.result.x_final[0], c.result.x_final[1])
        }),
        ("‖ω(T)‖∞", |c| {
            format!("{:.3e}", c.result.omega_final_inf)
        }),
        ("‖ṙ(T)‖∞", |c| {
            format!("{:.3e}", c.result.rdot_final_inf)
        }),
        ("‖(z − zf, x − xf, ω, ṙ)(T)‖", |c| {
            format!("{:.3e}", c.result.output_error)
        }),
        ("control energy ∫|u|²", |c| format!("{:.6e}", c.energy)),
        ("wall time", |c| format!("{:.1} ms", c.wall_ms)),
        ("plan", |c| c.extra.clone()),
    ];
    let names: Vec<String> = columns.iter().map(|c| c.name.clone()).collect();
    let cells: Vec<(String, Vec<String>)> = rows
        .iter()
        .map(|(label, cell)| (label.to_string(), columns.iter().map(cell).collect()))
        .collect();
    b.column_table(&names, &cells).heading(2, "Time responses");
    for (i, (caption, path)) in images.iter().enumerate() {
        b.heading(3, caption);
        b.image_file(&format!("plot{i}"), caption, path)?;
    }
    b.heading(2, "Motion (exact plan)");
    b.image_file("animation", "animation of the exact plan", anim)?;
    let mut command = format!("nonholonomic report --model {}", resolved.name);
    for p in &a.params {
        let _ = write!(command, " --param {p}");
    }
    let _ = write!(
        command,
        " --zf={},{},{} --xf={},{}",
        zf[0], zf[1], zf[2], xf[0], xf[1]
    );
    for (flag, v) in [
        ("--x-tilde-3", &a.maneuver.x_tilde_3),
        ("--k", &a.maneuver.k),
        ("--omega-v", &a.maneuver.omega_v),
        ("--omega-tilde", &a.maneuver.omega_tilde),
    ] {
        if let Some(v) = v {
            let _ = write!(command, " {flag}={v}");
        }
    }
    if let Some(h) = a.harmonics {
        let _ = write!(command, " --harmonics {h}");
    }
    let _ = write!(command, " --output {}", a.output.display());
    b.heading(2, "Reproduce").command(&command);
    Ok(b)
}
