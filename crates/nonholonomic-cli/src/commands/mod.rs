//! The subcommands: each turns validated arguments into a request of the
//! library facade ([`nonholonomic_models::api`]), prints the outcome (a
//! summary, or its JSON serialization) and writes the files asked for. No
//! command knows which kind of model it holds.

mod analyze;
mod animate;
mod check_model;
mod models;
mod normal_form;
mod plan;
mod report;
mod simulate;
mod singularity;

use anyhow::{Result, bail};
use nonholonomic::param::BasisSpec;
use nonholonomic_models::api::{self, ApiError, Family, InitialKind, ManeuverSpec};

use crate::Outcome;
use crate::args::{
    BasisArg, BasisArgs, Cli, Command, FamilyArg, InitialArg, ManeuverArgs, ModelArgs,
};
use crate::input;

/// Run the parsed command line.
pub fn run(cli: Cli) -> Result<Outcome> {
    match cli.command {
        Command::Models { json } => models::run(json),
        Command::Plan(a) => plan::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Analyze(a) => analyze::run(&a),
        Command::Singularity(a) => singularity::run(&a),
        Command::NormalForm(a) => normal_form::run(&a),
        Command::Animate(a) => animate::run(&a),
        Command::Report(a) => report::run(&a),
        Command::CheckModel { file, params, json } => check_model::run(&file, &params, json),
    }
}

/// A facade error in the command line's words: a bad request field is
/// named by its flag (`rank_tol` → `--rank-tol`).
pub fn cli_error(e: ApiError) -> anyhow::Error {
    match e {
        ApiError::Field { field, reason } => anyhow::anyhow!("{} {reason}", flag(field)),
        ApiError::Request(msg) => anyhow::anyhow!("{}", flags_for_fields(&msg)),
        other => anyhow::Error::new(other),
    }
}

/// The flag of a request field: `rank_tol` → `--rank-tol`, and the σ-grid's
/// fields by their `--grid-*` names.
fn flag(field: &str) -> String {
    let name = match field {
        "coordinate_range" => "grid_range",
        "param_range" => "grid_param_range",
        "coordinate" => "grid_coordinate",
        "param" => "grid_param",
        "bounds" => "bound",
        "constraints" => "constraint",
        other => other,
    };
    format!("--{}", name.replace('_', "-"))
}

/// Respell the request fields a message names in backticks as flags:
/// "give `zf` and `x_tilde_3`" → "give --zf and --x-tilde-3".
fn flags_for_fields(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len() + 8);
    for (i, part) in msg.split('`').enumerate() {
        if i % 2 == 1 {
            out.push_str(&flag(part));
        } else {
            out.push_str(part);
        }
    }
    out
}

/// `Result<T, ApiError>` → `anyhow::Result<T>` with flag names.
pub trait CliResult<T> {
    /// Convert.
    fn cli(self) -> Result<T>;
}

impl<T> CliResult<T> for std::result::Result<T, ApiError> {
    fn cli(self) -> Result<T> {
        self.map_err(cli_error)
    }
}

/// The model named by `--model` (default `src-manipulator`) with the
/// parameters of its default task and the `--param` overrides.
pub fn model_with_defaults(m: &ModelArgs) -> Result<api::Model> {
    let user = input::params(&m.params)?;
    let name = m.model.as_deref().unwrap_or("src-manipulator");
    api::Model::with_default_params(name, &user).cli()
}

/// The basis chosen on the command line.
pub fn basis_spec(b: &BasisArgs) -> Result<BasisSpec> {
    let basis = b.basis.unwrap_or(BasisArg::Fourier);
    // A size option of another basis would be silently ignored: refuse it.
    let (own, name) = match basis {
        BasisArg::Fourier => ("--harmonics", "fourier"),
        BasisArg::Legendre => ("--degree", "legendre"),
        BasisArg::PiecewiseConstant => ("--segments", "piecewise-constant"),
        BasisArg::PiecewiseLinear => ("--segments", "piecewise-linear"),
    };
    for (flag, given, basis_of) in [
        ("--harmonics", b.harmonics.is_some(), "fourier"),
        ("--degree", b.degree.is_some(), "legendre"),
        (
            "--segments",
            b.segments.is_some(),
            "piecewise-constant or piecewise-linear",
        ),
    ] {
        if given && flag != own {
            bail!(
                "{flag} sizes the {basis_of} basis, not the {name} basis; drop {flag} or give --basis {}",
                basis_of.split(' ').next().unwrap_or(basis_of)
            );
        }
    }
    Ok(match basis {
        BasisArg::Fourier => BasisSpec::Fourier {
            harmonics: b.harmonics.unwrap_or(2),
        },
        BasisArg::Legendre => BasisSpec::Legendre {
            degree: b.degree.unwrap_or(4),
        },
        BasisArg::PiecewiseConstant => BasisSpec::PiecewiseConstant {
            segments: b.segments.unwrap_or(10),
        },
        BasisArg::PiecewiseLinear => BasisSpec::PiecewiseLinear {
            segments: b.segments.unwrap_or(10),
        },
    })
}

/// The basis, or `None` for the Fourier default (2 harmonics for tasks,
/// 8 per torque for Chaplygin maneuvers: the library decides).
pub fn basis_request(b: &BasisArgs) -> Result<Option<BasisSpec>> {
    let spec = basis_spec(b)?;
    Ok(match (b.basis.unwrap_or(BasisArg::Fourier), b.harmonics) {
        (BasisArg::Fourier, None) => None,
        _ => Some(spec),
    })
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

/// Parse a fixed-length vector option.
pub fn fixed_opt<const N: usize>(what: &str, text: &Option<String>) -> Result<Option<[f64; N]>> {
    text.as_deref().map(|t| fixed::<N>(what, t)).transpose()
}

/// The Chaplygin maneuver options as a library maneuver spec.
pub fn maneuver_spec(m: &ManeuverArgs) -> Result<ManeuverSpec> {
    let number = |flag: &str, t: &Option<String>| -> Result<Option<f64>> {
        t.as_deref().map(|t| input::number(flag, t)).transpose()
    };
    let k = match &m.k {
        None => None,
        Some(t) => {
            let v = fixed::<4>("--k", t)?;
            if v.iter().any(|x| x.fract() != 0.0 || *x < 2.0 || *x > 1e6) {
                anyhow::bail!("--k {t}: give four integers greater than one, e.g. 4,3,2,2");
            }
            Some(v.map(|x| x as u32))
        }
    };
    Ok(ManeuverSpec {
        zf: fixed_opt::<3>("--zf", &m.zf)?,
        xf: fixed_opt::<2>("--xf", &m.xf)?,
        x_tilde_3: number("--x-tilde-3", &m.x_tilde_3)?,
        k,
        omega_v: number("--omega-v", &m.omega_v)?,
        omega_tilde: number("--omega-tilde", &m.omega_tilde)?,
        family: m.family.map(|f| match f {
            FamilyArg::Sphere => Family::Sphere,
            FamilyArg::Top => Family::Top,
        }),
        initial: m.initial.map(|i| match i {
            InitialArg::Auto => InitialKind::Auto,
            InitialArg::Zero => InitialKind::Zero,
            InitialArg::Perturbative => InitialKind::Perturbative,
        }),
    })
}

/// Print an outcome: its JSON serialization, or its summary.
pub fn print<T: serde::Serialize + std::fmt::Display>(outcome: &T, json: bool) -> Result<()> {
    if json {
        let v = serde_json::to_value(outcome)?;
        crate::outln!("{}", serde_json::to_string_pretty(&v)?)?;
    } else {
        crate::outln!("{outcome}")?;
    }
    Ok(())
}
