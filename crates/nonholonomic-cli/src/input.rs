//! Parsing of numbers, vectors and parameter overrides given on the command line.

use anyhow::{Result, bail};

/// Parse one number: a decimal, or a multiple/fraction of pi (`pi`, `-pi/2`,
/// `3*pi/4`, `2pi`). Non-finite values are rejected.
pub fn number(what: &str, text: &str) -> Result<f64> {
    let t = text.trim();
    let value = t.parse::<f64>().ok().or_else(|| pi_expression(t));
    match value {
        Some(v) if v.is_finite() => Ok(v),
        Some(v) => bail!("{what}: '{t}' is not finite ({v}); give a finite number"),
        None => bail!("{what}: '{t}' is not a number; write e.g. 1.5708, pi/2 or -3*pi/4"),
    }
}

fn pi_expression(t: &str) -> Option<f64> {
    let lower = t.to_ascii_lowercase().replace(' ', "");
    let (sign, rest) = match lower.strip_prefix('-') {
        Some(r) => (-1.0, r.to_string()),
        None => (1.0, lower.trim_start_matches('+').to_string()),
    };
    let (num, den) = match rest.split_once('/') {
        Some((a, b)) => (a.to_string(), b.parse::<f64>().ok()?),
        None => (rest, 1.0),
    };
    let coef = num.strip_suffix("pi")?.trim_end_matches('*');
    let c = if coef.is_empty() {
        1.0
    } else {
        coef.parse::<f64>().ok()?
    };
    Some(sign * c * std::f64::consts::PI / den)
}

/// Parse a comma-separated vector.
pub fn vector(what: &str, text: &str) -> Result<Vec<f64>> {
    if text.trim().is_empty() {
        bail!("{what} is empty; give comma-separated numbers, e.g. 0,1.5708,0");
    }
    text.split(',').map(|s| number(what, s)).collect()
}

/// Parse `NAME=VALUE` overrides.
pub fn params(items: &[String]) -> Result<Vec<(String, f64)>> {
    items
        .iter()
        .map(|item| {
            let Some((k, v)) = item.split_once('=') else {
                bail!("--param '{item}' must have the form NAME=VALUE, e.g. --param p3=0.2");
            };
            Ok((
                k.trim().to_string(),
                number(&format!("parameter {}", k.trim()), v)?,
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_pi_forms() {
        let pi = std::f64::consts::PI;
        for (t, v) in [
            ("1.5", 1.5),
            ("pi", pi),
            ("-pi/2", -pi / 2.0),
            ("3*pi/4", 0.75 * pi),
            ("2pi", 2.0 * pi),
        ] {
            assert!((number("x", t).expect("parses") - v).abs() < 1e-15, "{t}");
        }
        assert!(number("x", "nan").is_err());
        assert!(number("x", "inf").is_err());
        assert!(number("x", "abc").is_err());
        assert!(vector("x", "").is_err());
        assert_eq!(vector("x", "1, 2,3").expect("parses"), vec![1.0, 2.0, 3.0]);
        assert!(params(&["p3".into()]).is_err());
        assert_eq!(
            params(&["p3=0.2".into()]).expect("parses"),
            vec![("p3".to_string(), 0.2)]
        );
    }
}
