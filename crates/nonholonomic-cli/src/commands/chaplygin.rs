//! `plan` and `simulate` for the Chaplygin sphere/top models: the
//! perturbative planner of Sec. 6 and exact planning on the full dynamics,
//! reported in the paper's coordinates (z = log(R(0)ᵀR), x, ω, r, ṙ).

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use nonholonomic::param::BasisSpec;
use nonholonomic::plan::{Method, PlannerOptions};
use nonholonomic::sim::{self, IntegratorOptions, Trajectory};
use nonholonomic::system::ControlAffine;
use nonholonomic_models::chaplygin::exact::{
    ExactOptions, InitialControl, plan_exact, torque_basis,
};
use nonholonomic_models::chaplygin::perturbation::{
    Family, ManeuverResult, PerturbationOptions, PerturbativePlan, maneuver_result,
    plan_perturbative, simulate_plan,
};
use nonholonomic_models::chaplygin::{ChaplyginRobot, OMEGA, POS, SHAPE};
use nonholonomic_models::registry::Model;
use nonholonomic_viz::{Panel, PanelSeries};
use serde_json::json;

use super::{Resolved, resolve_model};
use crate::Outcome;
use crate::args::{InitialArg, ManeuverArgs, MethodArg, PlanArgs, SimulateArgs};
use crate::input;
use nonholonomic::param::Control;

/// Whether `--model` names a Chaplygin model.
pub fn is_chaplygin(name: Option<&str>) -> bool {
    name.is_some_and(|n| {
        n.starts_with("chaplygin-")
            || (nonholonomic_models::registry::is_file(n)
                && nonholonomic_models::chaplygin::file::is_chaplygin_file(n))
    })
}

/// Reject the Chaplygin maneuver options on other models.
pub fn reject_maneuver_args(m: &ManeuverArgs) -> Result<()> {
    let given = [
        ("--zf", m.zf.is_some()),
        ("--xf", m.xf.is_some()),
        ("--x-tilde-3", m.x_tilde_3.is_some()),
        ("--k", m.k.is_some()),
        ("--omega-v", m.omega_v.is_some()),
        ("--omega-tilde", m.omega_tilde.is_some()),
        ("--initial", m.initial.is_some()),
        ("--family", m.family.is_some()),
    ];
    if let Some((flag, _)) = given.iter().find(|(_, g)| *g) {
        bail!(
            "{flag} is an option of the Chaplygin models (--model chaplygin-sphere|chaplygin-top)"
        );
    }
    Ok(())
}

pub fn robot(r: &Resolved) -> Result<&ChaplyginRobot> {
    match &r.model {
        Model::Chaplygin(b) => Ok(b),
        _ => bail!("model '{}' is not a Chaplygin model", r.name),
    }
}

fn fixed<const N: usize>(what: &str, text: &str) -> Result<[f64; N]> {
    let v = input::vector(what, text)?;
    v.as_slice().try_into().map_err(|_| {
        anyhow::anyhow!(
            "{what} has {} entries but {N} are needed; give {N} comma-separated numbers",
            v.len()
        )
    })
}

/// The maneuver and perturbative-planner options from the command line.
pub fn maneuver(m: &ManeuverArgs, robot: &ChaplyginRobot) -> Result<PerturbationOptions> {
    let sphere = robot.is_sphere();
    let (zf, xf) = match (&m.zf, &m.xf) {
        (None, None) => (
            if sphere {
                [0.006, -0.006, 0.006]
            } else {
                [0.0, 0.0, 0.1]
            },
            [0.0; 2],
        ),
        (z, x) => (
            z.as_deref().map_or(Ok([0.0; 3]), |t| fixed("--zf", t))?,
            x.as_deref().map_or(Ok([0.0; 2]), |t| fixed("--xf", t))?,
        ),
    };
    let scalar = |flag: &str, t: &Option<String>, default: f64| -> Result<f64> {
        t.as_deref().map_or(Ok(default), |t| input::number(flag, t))
    };
    let pi = std::f64::consts::PI;
    let k = match &m.k {
        None => [4, 3, 2, 2],
        Some(t) => {
            let v = fixed::<4>("--k", t)?;
            if v.iter().any(|x| x.fract() != 0.0 || *x < 2.0 || *x > 1e6) {
                bail!("--k {t}: give four integers greater than one, e.g. 4,3,2,2");
            }
            v.map(|x| x as u32)
        }
    };
    Ok(PerturbationOptions {
        zf,
        xf,
        x_tilde_3: m
            .x_tilde_3
            .as_deref()
            .map(|t| input::number("--x-tilde-3", t))
            .transpose()?,
        k,
        omega_v: scalar("--omega-v", &m.omega_v, if sphere { 1.0 } else { 5.0 * pi })?,
        omega_tilde: scalar(
            "--omega-tilde",
            &m.omega_tilde,
            if sphere { 1.0 } else { 20.0 * pi },
        )?,
        family: m.family.map(|f| match f {
            crate::args::FamilyArg::Sphere => Family::Sphere,
            crate::args::FamilyArg::Top => Family::Top,
        }),
        start: [1.0, 0.0, 0.0, 0.0],
    })
}

pub fn integrator(rtol: f64) -> Result<IntegratorOptions> {
    if !(rtol.is_finite() && rtol > 0.0) {
        bail!("--rtol {rtol} must be a finite number > 0");
    }
    Ok(IntegratorOptions {
        rtol,
        atol: rtol,
        max_steps: 200_000,
    })
}

/// The paper's coordinates of a trajectory: (z, x, ω, r, ṙ) and the torques.
fn paper_trajectory(robot: &ChaplyginRobot, tr: &Trajectory, start: &[f64; 4]) -> Trajectory {
    let n = robot.actuators();
    let q =
        tr.q.iter()
            .map(|q| {
                let mut v = robot.exponential_coordinates(q, start).to_vec();
                v.extend_from_slice(&q[POS..POS + 2]);
                v.extend_from_slice(&q[OMEGA..OMEGA + 3]);
                v.extend_from_slice(&q[SHAPE..SHAPE + 2 * n]);
                v
            })
            .collect();
    Trajectory {
        t: tr.t.clone(),
        q,
        u: tr.u.clone(),
    }
}

fn paper_names(robot: &ChaplyginRobot) -> Vec<String> {
    let n = robot.actuators();
    let mut v: Vec<String> = ["z1", "z2", "z3", "x1", "x2", "w1", "w2", "w3"]
        .map(String::from)
        .to_vec();
    v.extend((1..=n).map(|i| format!("r{i}")));
    v.extend((1..=n).map(|i| format!("rdot{i}")));
    v
}

pub fn write_outputs(
    robot: &ChaplyginRobot,
    tr: &Trajectory,
    title: String,
    goal: Option<(&[f64; 3], &[f64; 2])>,
    csv: Option<&Path>,
    plot: Option<&Path>,
) -> Result<()> {
    let paper = paper_trajectory(robot, tr, &[1.0, 0.0, 0.0, 0.0]);
    let names = paper_names(robot);
    let inputs: Vec<String> = (1..=robot.actuators()).map(|i| format!("u{i}")).collect();
    if let Some(path) = csv {
        crate::output::write_csv_named(path, &names, &inputs, &paper)?;
    }
    if let Some(path) = plot {
        let n = robot.actuators();
        let column = |k: usize| paper.q.iter().map(|q| q[k]).collect::<Vec<f64>>();
        let series = |range: std::ops::Range<usize>, goal: &dyn Fn(usize) -> Option<f64>| {
            range
                .map(|k| PanelSeries {
                    name: names[k].clone(),
                    values: column(k),
                    goal: goal(k),
                })
                .collect::<Vec<_>>()
        };
        let zgoal = |k: usize| goal.map(|g| g.0[k]);
        let xgoal = |k: usize| goal.map(|g| g.1[k - 3]);
        let zero = |_: usize| goal.map(|_| 0.0);
        let none = |_: usize| None;
        let torques = (0..n)
            .map(|j| PanelSeries {
                name: inputs[j].clone(),
                values: paper.u.iter().map(|u| u[j]).collect(),
                goal: None,
            })
            .collect();
        // Rotors turn (rad) under torques (N m); sliders move (m) under forces (N).
        let (shape, rate, effort) = if robot.has_rotors() {
            ("rad", "rad/s", "N m")
        } else {
            ("m", "m/s", "N")
        };
        let panel = |caption: &str, unit: Option<&str>, series| Panel {
            caption: caption.into(),
            unit: unit.map(String::from),
            series,
        };
        let panels = [
            panel(
                "attitude z = log(R(0)ᵀR(t))",
                Some("rad"),
                series(0..3, &zgoal),
            ),
            panel("contact point x", Some("m"), series(3..5, &xgoal)),
            panel(
                "body angular velocity ω",
                Some("rad/s"),
                series(5..8, &zero),
            ),
            panel("shape r (free at T)", Some(shape), series(8..8 + n, &none)),
            panel(
                "shape velocity ṙ",
                Some(rate),
                series(8 + n..8 + 2 * n, &zero),
            ),
            // (With the paper's inputs ũ, u = Δ(Γ) ũ, the unit is not u's.)
            panel(
                "actuator torques u",
                (!robot.has_shape_inputs()).then_some(effort),
                torques,
            ),
        ];
        nonholonomic_viz::write_panels(path, &title, &paper.t, &panels)?;
    }
    Ok(())
}

fn plan_json(p: &PerturbativePlan) -> serde_json::Value {
    json!({
        "a": p.a, "b": p.b, "x_tilde": p.x_tilde, "k": p.k,
        "omega_v": p.omega_v, "omega_tilde": p.omega_tilde, "T": p.horizon,
        "t1": p.t1, "family": p.family, "i_star": p.i_star, "relabel": p.relabel,
        "z1_predicted": p.z1_predicted,
    })
}

fn result_json(r: &ManeuverResult) -> serde_json::Value {
    json!({
        "z_final": r.z_final, "x_final": r.x_final,
        "omega_final_inf": r.omega_final_inf, "rdot_final_inf": r.rdot_final_inf,
        "configuration_error": r.configuration_error,
        "output_error": r.output_error,
    })
}

fn print_result(r: &ManeuverResult) {
    println!(
        "  z(T) = ({:+.6e}, {:+.6e}, {:+.6e})",
        r.z_final[0], r.z_final[1], r.z_final[2]
    );
    println!("  x(T) = ({:+.6e}, {:+.6e})", r.x_final[0], r.x_final[1]);
    println!(
        "  |omega(T)|inf = {:.4e}, |rdot(T)|inf = {:.4e}",
        r.omega_final_inf, r.rdot_final_inf
    );
    println!("  |(z, x)(T) - (zf, xf)| = {:.4e}", r.configuration_error);
}

/// The exact planner's initial control from `--initial` and `--guess FILE`.
fn initial_control(
    a: &PlanArgs,
    opts: &ExactOptions,
    robot: &ChaplyginRobot,
) -> Result<InitialControl> {
    let from_file = match a.guess.as_str() {
        "default" => None,
        "zero" => Some(InitialControl::Zero),
        path => {
            let c = crate::control::read(Path::new(path))?;
            let param = torque_basis(robot, opts.horizon, opts.harmonics)?;
            if c.spec
                != (BasisSpec::Fourier {
                    harmonics: opts.harmonics,
                })
                || (c.horizon - opts.horizon).abs() > 1e-12 * opts.horizon
            {
                bail!(
                    "--guess {path}: the control must be Fourier with {} harmonics on [0, {}] (give --harmonics/--horizon to match it)",
                    opts.harmonics,
                    opts.horizon
                );
            }
            let l = c.coefficients.concat();
            if l.len() != param.n_params() {
                bail!(
                    "--guess {path}: {} coefficients given, {} needed",
                    l.len(),
                    param.n_params()
                );
            }
            Some(InitialControl::Given(l))
        }
    };
    Ok(match (from_file, a.maneuver.initial) {
        (Some(_), Some(_)) => bail!("give either --guess or --initial, not both"),
        (Some(c), None) => c,
        (None, arg) => initial_from(arg),
    })
}

/// The exact planner's initial control named by `--initial` (default auto).
pub fn initial_from(arg: Option<InitialArg>) -> InitialControl {
    match arg {
        None | Some(InitialArg::Auto) => InitialControl::Auto,
        Some(InitialArg::Zero) => InitialControl::Zero,
        Some(InitialArg::Perturbative) => InitialControl::Perturbative,
    }
}

/// What the perturbative result means: its error is O(ε²) (10–11% of the
/// maneuver's size in the paper's sphere examples), so a maneuver whose final
/// error exceeds half its size is outside the planner's range.
fn perturbative_message(r: &ManeuverResult, m: &PerturbationOptions) -> String {
    let size = m.zf.iter().chain(&m.xf).map(|v| v * v).sum::<f64>().sqrt();
    if r.output_error > 0.5 * size {
        format!(
            "warning: the error {:.3e} exceeds half the maneuver's size {size:.3e}: the maneuver is too large \
             for the perturbative planner (errors O(eps^2)); use --method jacobian",
            r.output_error
        )
    } else {
        format!(
            "perturbative plan (errors O(eps^2): {:.1}% of the maneuver's size), simulated on the full dynamics",
            100.0 * r.output_error / size.max(f64::MIN_POSITIVE)
        )
    }
}

/// `plan --model chaplygin-*`.
pub fn plan(a: &PlanArgs) -> Result<Outcome> {
    let name = a.model.model.clone().unwrap_or_default();
    if a.task.is_some() || a.start.is_some() || a.goal.is_some() {
        bail!(
            "the Chaplygin models plan maneuvers from rest: give --zf and --xf (not --task/--start/--goal)"
        );
    }
    let resolved = resolve_model(&name, &[], &a.model.params)?;
    let robot = robot(&resolved)?;
    let mopts = maneuver(&a.maneuver, robot)?;
    let integ = integrator(a.rtol)?;
    let params = super::super::output::params_json(&resolved);
    let t0 = Instant::now();
    let three_rotors = robot.has_rotors() && robot.actuators() == 3;
    let perturbative = if three_rotors {
        Some(plan_perturbative(robot, &mopts)?)
    } else {
        None
    };
    match a.method {
        MethodArg::Perturbation => {
            let p = perturbative.context("the perturbative planner needs three rotors")?;
            let tr = simulate_plan(robot, &p, &mopts.start, a.samples.max(1), &integ)?;
            let r = maneuver_result(robot, &tr, &mopts.start, &mopts.zf, &mopts.xf, &tr.u);
            let wall = t0.elapsed().as_secs_f64();
            let title = format!("{name} — perturbative plan, T = {:.4} s", p.horizon);
            write_outputs(
                robot,
                &tr,
                title,
                Some((&mopts.zf, &mopts.xf)),
                a.trajectory.as_deref(),
                a.plot.as_deref(),
            )?;
            if a.json {
                let mut v = json!({
                    "model": name, "params": params, "method": "perturbation",
                    "status": "planned",
                    "message": perturbative_message(&r, &mopts),
                    "zf": mopts.zf, "xf": mopts.xf,
                    "control_energy": r.control_energy, "wall_time_s": wall,
                    "plan": plan_json(&p),
                });
                merge(&mut v, result_json(&r));
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                println!("{name}: perturbative plan (Sec. 6), simulated on the full dynamics");
                println!(
                    "  zf = ({}, {}, {}), xf = ({}, {}), T = {:.6}",
                    mopts.zf[0], mopts.zf[1], mopts.zf[2], mopts.xf[0], mopts.xf[1], p.horizon
                );
                println!(
                    "  a = ({:.6}, {:.6}, {:.6}, {:.6}), b = ({:.6e}, {:.6e}, {:.6e})",
                    p.a[0], p.a[1], p.a[2], p.a[3], p.b[0], p.b[1], p.b[2]
                );
                println!(
                    "  x~ = ({:.6e}, {:.6e}, {:.6e}), k = {:?}, omega_v = {:.6}, omega~ = {:.6}",
                    p.x_tilde[0], p.x_tilde[1], p.x_tilde[2], p.k, p.omega_v, p.omega_tilde
                );
                print_result(&r);
                println!(
                    "  control energy = {:.6e}, wall time = {:.1} ms",
                    r.control_energy,
                    wall * 1e3
                );
                println!("  {}", perturbative_message(&r, &mopts));
            }
            Ok(Outcome::Success)
        }
        MethodArg::Jacobian | MethodArg::Pinv | MethodArg::Damped => {
            let horizon = match (a.horizon, &perturbative) {
                (Some(h), _) => h,
                (None, Some(p)) => p.horizon,
                // No perturbative plan (not three rotors): the paper's T = 4π.
                (None, None) => 4.0 * std::f64::consts::PI,
            };
            if !(horizon.is_finite() && horizon > 0.0) {
                bail!("--horizon {horizon} must be a finite number > 0 (seconds)");
            }
            let warm = perturbative
                .as_ref()
                .filter(|p| (p.horizon - horizon).abs() <= 1e-12 * horizon);
            let mut opts = ExactOptions::new(robot, mopts.zf, mopts.xf, horizon);
            opts.harmonics = a.basis.harmonics.unwrap_or(8);
            opts.initial = initial_control(a, &opts, robot)?;
            opts.planner = PlannerOptions {
                tol: a.tol,
                max_iter: a.max_iter,
                gamma: a.gamma,
                method: if a.method == MethodArg::Damped {
                    Method::Damped
                } else {
                    Method::Pseudoinverse
                },
                perturbation: a.perturbation,
                refine_energy: a.refine_energy,
                integrator: IntegratorOptions {
                    max_steps: 200_000,
                    ..integ
                },
                ..opts.planner
            };
            let harmonics = opts.harmonics;
            let ex = plan_exact(robot, &opts, warm)?;
            let wall = t0.elapsed().as_secs_f64();
            let rep = &ex.report;
            let param = torque_basis(robot, horizon, harmonics)?;
            let tr = sim::simulate(
                robot,
                &param,
                &rep.lambda,
                &{
                    let mut q0 = vec![0.0; robot.nx()];
                    q0[0] = 1.0;
                    q0
                },
                a.samples.max(1),
                &integ.tightened(1e-2),
            )
            .context("re-simulating the plan failed")?;
            let r = maneuver_result(robot, &tr, &mopts.start, &mopts.zf, &mopts.xf, &tr.u);
            let title = format!("{name} — exact plan ({:?}), T = {horizon:.4} s", rep.status);
            write_outputs(
                robot,
                &tr,
                title,
                Some((&mopts.zf, &mopts.xf)),
                a.trajectory.as_deref(),
                a.plot.as_deref(),
            )?;
            let control = Control::new(ex.basis, horizon, param.split(&rep.lambda));
            if a.json {
                let mut v = json!({
                    "model": name, "params": params, "method": "jacobian",
                    "status": crate::output::status_name(rep.status),
                    "message": rep.message, "iterations": rep.iterations,
                    "endpoint_error": rep.endpoint_error, "outputs": ex.outputs,
                    "zf": mopts.zf, "xf": mopts.xf, "horizon": horizon,
                    "warm_start": ex.warm_started, "initial": ex.initial,
                    "sigma_min": rep.sigma_min, "sigma_max": rep.sigma_max,
                    "control_energy": rep.control_energy, "wall_time_s": wall,
                    "singular_start": rep.singular_start, "refinement": rep.refinement,
                    "control": control,
                    "perturbative_plan": perturbative.as_ref().map(plan_json),
                });
                merge(&mut v, result_json(&r));
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                println!(
                    "{name}: exact plan on the full dynamics (Jacobian pseudoinverse, {harmonics} harmonics per torque, start: {})",
                    ex.initial
                );
                println!("  status: {:?} — {}", rep.status, rep.message);
                println!(
                    "  iterations = {}, output error = {:.3e}, sigma_min/max = {:.3e}/{:.3e}",
                    rep.iterations, rep.endpoint_error, rep.sigma_min, rep.sigma_max
                );
                print_result(&r);
                println!(
                    "  control energy = {:.6e}, wall time = {:.1} ms",
                    rep.control_energy,
                    wall * 1e3
                );
            }
            Ok(if rep.status.is_success() {
                Outcome::Success
            } else {
                Outcome::NotConverged
            })
        }
    }
}

fn merge(v: &mut serde_json::Value, extra: serde_json::Value) {
    if let (Some(o), serde_json::Value::Object(e)) = (v.as_object_mut(), extra) {
        o.extend(e);
    }
}

/// `simulate --model chaplygin-*`: the torques of a control file (or inline
/// coefficients) from a start state, or, without a control, the perturbative
/// plan of the maneuver options.
pub fn simulate(a: &SimulateArgs) -> Result<Outcome> {
    let name = a.model.model.clone().unwrap_or_default();
    let resolved = resolve_model(&name, &[], &a.model.params)?;
    let robot = robot(&resolved)?;
    let integ = integrator(a.rtol)?;
    let samples = a.samples.max(1);
    let mut q0 = vec![0.0; robot.nx()];
    q0[0] = 1.0;
    if let Some(text) = &a.start {
        q0 = input::vector("--start", text)?;
        if q0.len() != robot.nx() {
            bail!(
                "--start has {} coordinates but the model has {} ({})",
                q0.len(),
                robot.nx(),
                robot.state_names().join(", ")
            );
        }
        let qn = q0[..4].iter().map(|v| v * v).sum::<f64>().sqrt();
        if (qn - 1.0).abs() > 1e-9 {
            bail!(
                "--start: the attitude quaternion (first four numbers) has norm {qn}; give a unit quaternion"
            );
        }
    }
    let start: [f64; 4] = [q0[0], q0[1], q0[2], q0[3]];
    let (tr, label, energy) = if a.control.is_none() && a.coefficients.is_none() {
        if a.start.is_some() {
            bail!(
                "without --control the simulation runs the perturbative plan from rest; drop --start or give --control"
            );
        }
        let mopts = maneuver(&a.maneuver, robot)?;
        let p = plan_perturbative(robot, &mopts)?;
        let tr = simulate_plan(robot, &p, &mopts.start, samples, &integ)?;
        let r = maneuver_result(robot, &tr, &start, &mopts.zf, &mopts.xf, &tr.u);
        (tr, "the perturbative plan".to_string(), r.control_energy)
    } else {
        reject_maneuver_args(&a.maneuver).context("with --control or --coefficients")?;
        let control = match (&a.control, &a.coefficients) {
            (Some(path), _) => crate::control::read(path)?,
            (None, Some(text)) => {
                let coefficients = text
                    .split(';')
                    .map(|row| input::vector("--coefficients", row))
                    .collect::<Result<Vec<_>>>()?;
                Control::new(
                    super::basis_spec(&a.basis),
                    a.horizon.unwrap_or(1.0),
                    coefficients,
                )
            }
            (None, None) => unreachable!("handled above"),
        };
        let param = super::parametrization(control.spec, control.horizon, &resolved.model)?;
        let p = param.basis().len();
        if control.coefficients.len() != robot.nu()
            || control.coefficients.iter().any(|c| c.len() != p)
        {
            bail!(
                "the control needs {} lists of {p} coefficients (one per torque)",
                robot.nu()
            );
        }
        let lambda = control.coefficients.concat();
        if let Some(v) = lambda.iter().find(|v| !v.is_finite()) {
            bail!("the control coefficients contain a non-finite value ({v})");
        }
        let tr = sim::simulate(robot, &param, &lambda, &q0, samples, &integ)
            .context("the simulation failed")?;
        (tr, "the given torques".to_string(), param.energy(&lambda))
    };
    let t_end = tr.t.last().copied().unwrap_or(0.0);
    let title = format!("{name} — simulation of {label} over [0, {t_end:.4}] s");
    write_outputs(
        robot,
        &tr,
        title,
        None,
        a.trajectory.as_deref(),
        a.plot.as_deref(),
    )?;
    let q = tr.final_state();
    let n = robot.actuators();
    let z = robot.exponential_coordinates(q, &start);
    let inf = |s: &[f64]| s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (e0, e1) = (robot.energy(&tr.q[0]), robot.energy(q));
    if a.json {
        let v = json!({
            "model": name, "params": super::super::output::params_json(&resolved),
            "control": label, "horizon": t_end, "final_state": q,
            "z_final": z, "x_final": [q[POS], q[POS + 1]],
            "omega_final": &q[OMEGA..OMEGA + 3], "r_final": &q[SHAPE..SHAPE + n],
            "rdot_final": &q[SHAPE + n..SHAPE + 2 * n],
            "omega_final_inf": inf(&q[OMEGA..OMEGA + 3]),
            "rdot_final_inf": inf(&q[SHAPE + n..SHAPE + 2 * n]),
            "energy_initial": e0, "energy_final": e1, "control_energy": energy,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("{name}: simulation of {label} over [0, {t_end:.6}] s");
        println!("  z(T) = ({:+.6e}, {:+.6e}, {:+.6e})", z[0], z[1], z[2]);
        println!("  x(T) = ({:+.6e}, {:+.6e})", q[POS], q[POS + 1]);
        println!(
            "  omega(T) = ({:+.4e}, {:+.4e}, {:+.4e})",
            q[OMEGA],
            q[OMEGA + 1],
            q[OMEGA + 2]
        );
        let fmt = |s: &[f64]| {
            s.iter()
                .map(|v| format!("{v:+.4e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        println!(
            "  r(T) = ({}), rdot(T) = ({})",
            fmt(&q[SHAPE..SHAPE + n]),
            fmt(&q[SHAPE + n..SHAPE + 2 * n])
        );
        println!("  energy {e0:.6e} -> {e1:.6e}, control energy = {energy:.6e}");
    }
    Ok(Outcome::Success)
}

/// `analyze --model chaplygin-*`: the controllability results of Sec. 5 and
/// the Appendix at the equilibrium Γe, with the numbers behind each verdict.
pub fn analyze(a: &crate::args::AnalyzeArgs) -> Result<Outcome> {
    use crate::args::ActuatorsArg;
    use nonholonomic_models::chaplygin::controllability::{self as ctrl, ControllabilityOptions};
    let name = a.model.model.clone().unwrap_or_default();
    if a.at.is_some() {
        bail!("the Chaplygin analysis is at an equilibrium at rest: give --gamma-e, not --at");
    }
    let resolved = resolve_model(&name, &[], &a.model.params)?;
    let model_robot = robot(&resolved)?;
    let sphere = model_robot.is_sphere();
    if a.actuators != ActuatorsArg::Model && !a.model.params.is_empty() {
        bail!(
            "--param applies to the model's own actuators; the paper's {:?} case has its own parameters (see `nonholonomic_models::chaplygin::controllability`)",
            a.actuators
        );
    }
    if a.slider_axis.is_some() && a.actuators != ActuatorsArg::OneSlider {
        bail!("--slider-axis needs --actuators one-slider");
    }
    let params = match a.actuators {
        ActuatorsArg::Model => model_robot.params().clone(),
        ActuatorsArg::TwoRotors if sphere => ctrl::two_rotor_sphere(),
        ActuatorsArg::TwoRotors => ctrl::two_rotor_top(),
        ActuatorsArg::OneSlider => {
            let axis = a
                .slider_axis
                .as_deref()
                .map_or(Ok([1.0, 2.0, 2.0]), |t| fixed("--slider-axis", t))?;
            ctrl::one_slider_top(axis)
        }
        ActuatorsArg::TwoSliders => ctrl::two_slider_top(),
    };
    let robot = ChaplyginRobot::new(params)?;
    let gamma_e = a
        .gamma_e
        .as_deref()
        .map_or(Ok([0.0, 0.0, 1.0]), |t| fixed("--gamma-e", t))?;
    if !(a.rank_tol > 0.0 && a.rank_tol < 1.0) {
        bail!("--rank-tol {} must be in (0, 1)", a.rank_tol);
    }
    let opts = ControllabilityOptions {
        rank_tol: a.rank_tol,
        bracket_degree: a.depth.clamp(1, 4),
        ..ControllabilityOptions::default()
    };
    let rep = ctrl::analyze(&robot, gamma_e, &opts)?;
    if a.json {
        let mut v = serde_json::to_value(&rep)?;
        merge(
            &mut v,
            json!({"model": name, "actuators": format!("{:?}", a.actuators)}),
        );
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{name}: controllability of the {} at Γe = ({:.4}, {:.4}, {:.4})",
            rep.case, rep.gamma_e[0], rep.gamma_e[1], rep.gamma_e[2]
        );
        println!("  verdict: {:?} ({})", rep.verdict, rep.source);
        println!("  reason:  {}", rep.reason);
        println!(
            "  A(Γe) singular values: {}",
            rep.connection
                .singular_values
                .iter()
                .map(|s| format!("{s:.4e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        println!(
            "  fibre accessibility (kinematic brackets to degree {}): rank {} of 5",
            rep.fibre_accessibility.degree, rep.fibre_accessibility.rank.rank
        );
        if let Some(d) = &rep.fibre_determinant {
            println!(
                "  Appendix 8.2 determinant: {:.6e} (closed form {:?}), Δ12 = {:.4e}",
                d.numeric, d.closed_form, d.delta12
            );
        }
        if let Some(t) = &rep.two_actuators {
            println!(
                "  Lemma 5.2: Γe·(A1×A2) = {:.6e}, JΓe·(M12(1)×M12(2))/det M11 residual {:.1e}",
                t.gamma_dot_a1_a2, t.identity_residual
            );
        }
        if let Some(s) = &rep.single_input {
            println!(
                "  Lemma A.1: <Y:Y> in the Krylov span: {} (relative residual {:.3e}; scalar {:?})",
                s.holds, s.span.relative, s.seed_scalar
            );
        }
        if let Some(s) = &rep.sliders {
            println!(
                "  Sec. 5.3 Case 2 condition holds: {} (identity residuals {:?})",
                s.holds, s.identity_residuals
            );
        }
    }
    Ok(Outcome::Success)
}
