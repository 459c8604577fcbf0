//! Chaplygin sphere/top models from TOML files: a user's own ball (any J,
//! centre of mass, rotor columns or sliders) for every command that takes
//! `--model FILE.toml`.
//!
//! ```toml
//! [chaplygin]
//! description = "the paper's top"        # optional
//! radius = 1.0                           # a [m]
//! mass = 2.0                             # m_T, sliders included [kg]
//! inertia = [[5, 0, 0], [0, 5, 0], [0, 0, 5]]   # J about the centre C (sliders at r = 0)
//! com = [0, 0, -0.1]                     # ρ_c relative to C (optional, default 0)
//! gravity = 9.81                         # g (optional, default 9.81)
//!
//! [[chaplygin.rotor]]                    # one table per rotor ...
//! column = [1.0, 0.1, 0.1]               # its column of M12 (J_i b_i)
//! inertia = 1.0                          # its axial inertia (M22 entry)
//!
//! # ... or one per slider (not both):
//! # [[chaplygin.slider]]
//! # axis = [0, 0, 1]                     # ν_i (normalised)
//! # offset = [0.3, 0.2, -0.4]            # ρ_i0, position at r = 0
//! # mass = 0.2                           # m_i
//! ```
//!
//! Plan limits as in every model file (`crate::declared_limits`): `[bounds]`
//! on the states q0..q3, x1, x2, w1..w3, r1.., rdot1.. and the inputs u1..,
//! and `[[constraint]]` tables over the states, e.g. a disc obstacle for the
//! contact point (`examples/models/chaplygin-sphere-obstacle.toml`).
//!
//! Overrides: `--param g=VALUE` (gravity). Validation is the model's
//! ([`ChaplyginRobot::new`]): a non-physical body is an error naming why.

use serde::Deserialize;

use super::{Actuators, ChaplyginError, ChaplyginParams, ChaplyginRobot};
use crate::declared_limits::{DeclaredLimits, PathConstraintSpec};
use crate::file_model::StateExpression;
use nonholonomic::system::ControlAffine;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    chaplygin: Body,
    /// Plan limits: `name = [lo, hi]` on states and inputs.
    #[serde(default)]
    bounds: toml::Table,
    /// Plan limits: path constraints `expr >= 0`.
    #[serde(default)]
    constraint: Vec<PathConstraintSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Body {
    #[serde(default)]
    description: Option<String>,
    radius: f64,
    mass: f64,
    inertia: [[f64; 3]; 3],
    #[serde(default)]
    com: [f64; 3],
    #[serde(default = "default_gravity")]
    gravity: f64,
    #[serde(default)]
    rotor: Vec<Rotor>,
    #[serde(default)]
    slider: Vec<Slider>,
}

fn default_gravity() -> f64 {
    9.81
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Rotor {
    column: [f64; 3],
    inertia: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Slider {
    axis: [f64; 3],
    offset: [f64; 3],
    mass: f64,
}

/// Largest file read (the same limit as the other model files).
const MAX_BYTES: u64 = 1 << 20;

fn invalid(path: &str, reason: String) -> ChaplyginError {
    ChaplyginError::Invalid {
        what: format!("file '{path}'"),
        reason,
    }
}

/// Whether `path` is a TOML file with a `[chaplygin]` table (read errors and
/// other files: false, so that they go to the general model-file loader,
/// which reports them).
pub fn is_chaplygin_file(path: &str) -> bool {
    crate::read_limited::read_text(std::path::Path::new(path), MAX_BYTES as usize)
        .ok()
        .is_some_and(|t| is_chaplygin_text(&t))
}

/// Whether model-file `text` is TOML with a `[chaplygin]` table.
pub fn is_chaplygin_text(text: &str) -> bool {
    text.len() <= MAX_BYTES as usize
        && toml::from_str::<toml::Table>(text).is_ok_and(|t| t.contains_key("chaplygin"))
}

/// Parse a `[chaplygin]` model from TOML text (`path` names it in errors).
pub fn parse(path: &str, text: &str) -> Result<(ChaplyginParams, Option<String>), ChaplyginError> {
    let f: File =
        toml::from_str(text).map_err(|e| invalid(path, crate::toml_error::one_line(text, &e)))?;
    let b = f.chaplygin;
    let actuators = match (b.rotor.is_empty(), b.slider.is_empty()) {
        (false, true) => Actuators::Rotors {
            columns: b.rotor.iter().map(|r| r.column).collect(),
            inertias: b.rotor.iter().map(|r| r.inertia).collect(),
        },
        (true, false) => Actuators::Sliders {
            axes: b.slider.iter().map(|s| s.axis).collect(),
            offsets: b.slider.iter().map(|s| s.offset).collect(),
            masses: b.slider.iter().map(|s| s.mass).collect(),
        },
        (true, true) => {
            return Err(invalid(
                path,
                "no actuators: add [[chaplygin.rotor]] tables (column, inertia) or [[chaplygin.slider]] tables (axis, offset, mass)".into(),
            ));
        }
        (false, false) => {
            return Err(invalid(
                path,
                "both rotors and sliders: a model has one kind of internal actuator".into(),
            ));
        }
    };
    Ok((
        ChaplyginParams {
            radius: b.radius,
            mass: b.mass,
            inertia: b.inertia,
            com: b.com,
            gravity: b.gravity,
            actuators,
        },
        b.description,
    ))
}

/// Load a `[chaplygin]` model file with overrides (`g` only).
pub fn load(path: &str, overrides: &[(String, f64)]) -> Result<ChaplyginRobot, ChaplyginError> {
    let text = crate::read_limited::read_text(std::path::Path::new(path), MAX_BYTES as usize)
        .map_err(|e| invalid(path, format!("cannot read it: {e}")))?;
    from_text(path, &text, overrides)
}

/// A `[chaplygin]` model from TOML `text` (`origin` names it in errors) with
/// overrides (`g` only).
pub fn from_text(
    origin: &str,
    text: &str,
    overrides: &[(String, f64)],
) -> Result<ChaplyginRobot, ChaplyginError> {
    let path = origin;
    let (mut p, _) = parse(path, text)?;
    for (k, v) in overrides {
        match k.as_str() {
            "g" => p.gravity = *v,
            other => {
                return Err(invalid(
                    path,
                    format!(
                        "it has no parameter '{other}'; a Chaplygin file takes --param g=VALUE only (edit the file for the rest)"
                    ),
                ));
            }
        }
    }
    let robot = ChaplyginRobot::new(p)?;
    let limits = limits(path, text, &robot)?;
    Ok(robot.with_declared_limits(limits))
}

/// The file's `[bounds]` and `[[constraint]]` over `robot`'s states and inputs.
fn limits(
    path: &str,
    text: &str,
    robot: &ChaplyginRobot,
) -> Result<DeclaredLimits, ChaplyginError> {
    let f: File =
        toml::from_str(text).map_err(|e| invalid(path, crate::toml_error::one_line(text, &e)))?;
    let states = robot.state_names();
    let inputs = robot.input_names();
    let names: Vec<&str> = states.iter().chain(&inputs).map(String::as_str).collect();
    DeclaredLimits::parse(
        &f.bounds,
        &f.constraint,
        &names,
        |reason| invalid(path, reason),
        |expr, what| {
            StateExpression::new(expr, &states, &[])
                .map(|_| ())
                .map_err(|e| invalid(path, format!("{what}: {e}")))
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOP: &str = r#"
[chaplygin]
radius = 1.0
mass = 2.0
inertia = [[5, 0, 0], [0, 5, 0], [0, 0, 5]]
com = [0, 0, -0.1]
[[chaplygin.rotor]]
column = [1.0, 0.1, 0.1]
inertia = 1.0
[[chaplygin.rotor]]
column = [0.1, 1.0, 0.1]
inertia = 1.0
[[chaplygin.rotor]]
column = [0.1, 0.1, 1.0]
inertia = 1.0
"#;

    #[test]
    fn the_paper_top_file_equals_the_built_in_parameters() {
        let (p, _) = parse("top.toml", TOP).expect("parses");
        assert_eq!(p, ChaplyginParams::paper_top());
    }

    #[test]
    fn limits_are_read_over_the_robots_states_and_inputs() {
        let text = format!(
            "{TOP}\n[bounds]\nu1 = [-0.2, 0.2]\nrdot3 = [-inf, 4]\n[[constraint]]\nname = \"disc\"\nexpr = \"(x1 - 1)^2 + x2^2 - 0.25\"\n"
        );
        let robot = from_text("top.toml", &text, &[]).expect("loads");
        let l = robot.declared_limits();
        assert_eq!(
            l.bounds,
            [
                ("u1".to_string(), Some(-0.2), Some(0.2)),
                ("rdot3".to_string(), None, Some(4.0))
            ]
        );
        assert_eq!(
            l.constraints,
            [("disc".to_string(), "(x1 - 1)^2 + x2^2 - 0.25".to_string())]
        );
        for (extra, needle) in [
            ("[bounds]\nu7 = [0, 1]\n", "u7: not a state or input"),
            ("[bounds]\nu1 = [1, 0]\n", "needs lo <= hi"),
            ("[[constraint]]\nexpr = \"x1 +\"\n", "constraint 1"),
            ("[[constraint]]\nexpr = \"y - 1\"\n", "y"),
        ] {
            let e = from_text("top.toml", &format!("{TOP}\n{extra}"), &[])
                .expect_err(needle)
                .to_string();
            assert!(
                e.contains(needle) && e.contains("top.toml"),
                "{needle}: {e}"
            );
        }
    }

    #[test]
    fn bad_files_name_the_problem() {
        let cases = [
            (TOP.replace("mass = 2.0", "mas = 2.0"), "mas"),
            (TOP.replace("[[chaplygin.rotor]]\ncolumn = [0.1, 0.1, 1.0]", "[[chaplygin.slider]]\naxis = [0.1, 0.1, 1.0]\noffset = [0, 0, 0]\nmass = 0.1\n[[chaplygin.rotor]]\ncolumn = [0.1, 0.1, 1.0]"), "both rotors and sliders"),
            ("[chaplygin]\nradius = 1.0\nmass = 2.0\ninertia = [[5,0,0],[0,5,0],[0,0,5]]\n".to_string(), "no actuators"),
            (TOP.replace("inertia = [[5, 0, 0]", "inertia = [[5, 0]"), "inertia"),
        ];
        for (text, needle) in cases {
            let e = parse("x.toml", &text).expect_err(needle).to_string();
            assert!(e.contains(needle) && e.contains("x.toml"), "{needle}: {e}");
        }
    }
}
