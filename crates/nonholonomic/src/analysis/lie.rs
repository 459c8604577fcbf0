//! Iterated Lie brackets of the drift and input fields, evaluated exactly at a
//! point by nested forward-mode AD.
//!
//! Convention: [X, Y](q) = DY(q)·X(q) − DX(q)·Y(q) (so [g₁, g₂] for the
//! unicycle g₁ = (cos θ, sin θ, 0), g₂ = (0, 0, 1) is (sin θ, −cos θ, 0)).
//! A bracket of degree k needs derivatives of the fields up to order k − 1;
//! each directional derivative is one more level of `Dual` nesting, so a
//! bracket costs 3^(k−1) field evaluations on nested duals and no symbolic
//! expression ever grows.

use std::fmt;

use num_dual::Dual;

use crate::error::{Error, Result, check_vector};
use crate::system::{ControlAffine, Scalar};

/// Highest bracket degree (length of the bracket word) supported.
pub const MAX_DEGREE: usize = 6;

/// A vector field built from the system's fields by Lie brackets.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Field {
    /// The drift f.
    Drift,
    /// The input field gⱼ (0-based index).
    Input(usize),
    /// The bracket [X, Y].
    Bracket(Box<Field>, Box<Field>),
}

impl Field {
    /// The bracket [a, b].
    pub fn bracket(a: Field, b: Field) -> Field {
        Field::Bracket(Box::new(a), Box::new(b))
    }
    /// Length of the bracket word (generators have degree 1).
    pub fn degree(&self) -> usize {
        match self {
            Field::Drift | Field::Input(_) => 1,
            Field::Bracket(a, b) => a.degree() + b.degree(),
        }
    }
    /// Nesting depth (generators 0, [X, Y] one more than the deeper of X, Y).
    pub fn depth(&self) -> usize {
        match self {
            Field::Drift | Field::Input(_) => 0,
            Field::Bracket(a, b) => 1 + a.depth().max(b.depth()),
        }
    }
    /// Whether the drift occurs in it.
    pub fn uses_drift(&self) -> bool {
        match self {
            Field::Drift => true,
            Field::Input(_) => false,
            Field::Bracket(a, b) => a.uses_drift() || b.uses_drift(),
        }
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Field::Drift => write!(f, "f"),
            Field::Input(j) => write!(f, "g{}", j + 1),
            Field::Bracket(a, b) => write!(f, "[{a}, {b}]"),
        }
    }
}

fn generator<S: Scalar, M: ControlAffine + ?Sized>(sys: &M, field: &Field, q: &[S]) -> Vec<S> {
    let (n, m) = (sys.nx(), sys.nu());
    let mut f = vec![S::from(0.0); n];
    let mut g = vec![S::from(0.0); n * m];
    sys.fields(q, &mut f, &mut g);
    match field {
        Field::Input(j) => (0..n).map(|i| g[i * m + j]).collect(),
        _ => f,
    }
}

macro_rules! eval_levels {
    ($name:ident) => {
        fn $name<S: Scalar, M: ControlAffine + ?Sized>(sys: &M, field: &Field, q: &[S]) -> Vec<S> {
            generator(sys, field, q)
        }
    };
    ($name:ident, $inner:ident) => {
        fn $name<S: Scalar, M: ControlAffine + ?Sized>(sys: &M, field: &Field, q: &[S]) -> Vec<S> {
            match field {
                Field::Bracket(a, b) => {
                    // X = a(q); (Y, DY·X) from b at q + εX; DX·Y from a at q + εY.
                    let x = $inner::<S, M>(sys, a, q);
                    let qx: Vec<Dual<S>> = q
                        .iter()
                        .zip(&x)
                        .map(|(qi, xi)| Dual::new(*qi, *xi))
                        .collect();
                    let yd = $inner::<Dual<S>, M>(sys, b, &qx);
                    let qy: Vec<Dual<S>> = q
                        .iter()
                        .zip(&yd)
                        .map(|(qi, yi)| Dual::new(*qi, yi.re))
                        .collect();
                    let xd = $inner::<Dual<S>, M>(sys, a, &qy);
                    yd.iter().zip(&xd).map(|(y, x)| y.eps - x.eps).collect()
                }
                _ => generator(sys, field, q),
            }
        }
    };
}

eval_levels!(depth0);
eval_levels!(depth1, depth0);
eval_levels!(depth2, depth1);
eval_levels!(depth3, depth2);
eval_levels!(depth4, depth3);
eval_levels!(depth5, depth4);

/// The value of `field` at `q` (exact up to rounding), generic over the
/// scalar so that brackets can themselves be differentiated.
///
/// ```
/// use nonholonomic::analysis::{Field, eval_field};
/// use nonholonomic::system::{ControlAffine, Scalar};
/// struct Unicycle;
/// impl ControlAffine for Unicycle {
///     fn nx(&self) -> usize { 3 }
///     fn nu(&self) -> usize { 2 }
///     fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
///         let z = S::from(0.0);
///         f.iter_mut().for_each(|v| *v = z);
///         g.copy_from_slice(&[q[2].cos(), z, q[2].sin(), z, z, S::from(1.0)]);
///     }
/// }
/// let b = Field::bracket(Field::Input(0), Field::Input(1));
/// let v = eval_field(&Unicycle, &b, &[0.0, 0.0, 0.3])?;
/// assert!((v[0] - 0.3f64.sin()).abs() < 1e-15 && (v[1] + 0.3f64.cos()).abs() < 1e-15);
/// # Ok::<(), nonholonomic::Error>(())
/// ```
pub fn eval_field<M: ControlAffine + ?Sized>(
    sys: &M,
    field: &Field,
    q: &[f64],
) -> Result<Vec<f64>> {
    check_vector("point", q, sys.nx())?;
    check_field(sys, field)?;
    let v = match field.depth() {
        0 => depth0::<f64, M>(sys, field, q),
        1 => depth1::<f64, M>(sys, field, q),
        2 => depth2::<f64, M>(sys, field, q),
        3 => depth3::<f64, M>(sys, field, q),
        4 => depth4::<f64, M>(sys, field, q),
        _ => depth5::<f64, M>(sys, field, q),
    };
    // A field or one of its derivatives undefined at q (sqrt at 0, overflow):
    // a singular point to report, never a NaN for the linear algebra.
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(Error::Undefined {
            what: format!("the field {field}"),
            at: q.to_vec(),
            detail: format!(
                "its component {} is {x}: the model or its derivatives are not defined there (e.g. sqrt or a power at 0, or an overflow); analyse at another point",
                i + 1
            ),
        });
    }
    Ok(v)
}

fn check_field<M: ControlAffine + ?Sized>(sys: &M, field: &Field) -> Result<()> {
    if field.depth() + 1 > MAX_DEGREE {
        return Err(Error::InvalidOption {
            what: "bracket".into(),
            reason: format!(
                "{field} is nested {} deep; at most {} is supported",
                field.depth(),
                MAX_DEGREE - 1
            ),
        });
    }
    fn inputs_ok(f: &Field, m: usize) -> bool {
        match f {
            Field::Drift => true,
            Field::Input(j) => *j < m,
            Field::Bracket(a, b) => inputs_ok(a, m) && inputs_ok(b, m),
        }
    }
    if !inputs_ok(field, sys.nu()) {
        return Err(Error::InvalidOption {
            what: "bracket".into(),
            reason: format!("{field} names an input field beyond g{}", sys.nu()),
        });
    }
    Ok(())
}
