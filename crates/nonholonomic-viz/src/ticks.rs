//! Tick spacing and tick labels as plain numbers ("0.05", "-12", "250"),
//! never in exponent form.

/// The tick spacing, 1, 2 or 5 × 10^k, nearest at or above `raw` (1 for a
/// spacing that is not a finite positive number).
pub fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p10 = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|f| f * p10)
        .find(|s| *s >= raw * (1.0 - 1e-12))
        .unwrap_or(10.0 * p10)
}

/// The label of tick `v` on ticks `step` apart: as many decimals as the
/// step needs, a plain number; values within 1e-6 steps of 0 print as "0".
pub fn tick_label(v: f64, step: f64) -> String {
    let step = if step.is_finite() && step > 0.0 {
        step
    } else {
        1.0
    };
    let decimals = (-(step.log10() + 1e-9).floor()).clamp(0.0, 12.0) as usize;
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    format!("{v:.decimals$}")
}

/// The label of tick `v` on an axis spanning `span`, with the fewest
/// decimals (at most 12) that show `v` to a millionth of the span: suits
/// the round tick values a plotting library picks itself. Values within a
/// millionth of the span of 0 print as "0".
pub fn plain_label(v: f64, span: f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let span = if span.is_finite() && span > 0.0 {
        span
    } else {
        v.abs().max(1.0)
    };
    let tol = span * 1e-6;
    if v.abs() <= tol {
        return "0".to_string();
    }
    for k in 0..=12usize {
        let scale = 10f64.powi(k as i32);
        if ((v * scale).round() / scale - v).abs() <= tol {
            return format!("{v:.k$}");
        }
    }
    format!("{v:.12}")
}

/// Evenly spaced nice ticks (multiples of the step) covering [lo, hi],
/// about `n` of them, with their step.
pub fn ticks(lo: f64, hi: f64, n: usize) -> (Vec<f64>, f64) {
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let step = nice_step((hi - lo) / n.max(1) as f64);
    if !(lo.is_finite() && hi.is_finite()) {
        return (vec![], step);
    }
    let k0 = (lo / step - 1e-9).ceil() as i64;
    let k1 = (hi / step + 1e-9).floor() as i64;
    let v = (k0..=k1.min(k0 + 1000)).map(|k| k as f64 * step).collect();
    (v, step)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_plain_numbers() {
        assert_eq!(tick_label(0.05, 0.05), "0.05");
        assert_eq!(tick_label(-0.1, 0.05), "-0.10");
        assert_eq!(tick_label(250.0, 50.0), "250");
        assert_eq!(tick_label(1e-19, 0.2), "0.0");
        assert_eq!(plain_label(0.05, 1.0), "0.05");
        assert_eq!(plain_label(0.30000000000000004, 1.0), "0.3");
        assert_eq!(plain_label(-12.0, 10.0), "-12");
        assert_eq!(plain_label(1e-17, 2.0), "0");
        assert_eq!(plain_label(0.0025, 0.01), "0.0025");
        assert_eq!(plain_label(1500.0, 2000.0), "1500");
        for v in [0.05, 5e-2, 1e-3, 123.5, -0.75] {
            let s = plain_label(v, 1.0);
            assert!(!s.contains('e'), "{s}");
        }
    }

    #[test]
    fn steps_are_1_2_5_times_powers_of_ten() {
        assert_eq!(nice_step(0.3), 0.5);
        assert_eq!(nice_step(0.05), 0.05);
        assert_eq!(nice_step(7.0), 10.0);
        assert_eq!(nice_step(f64::NAN), 1.0);
        let (t, s) = ticks(-0.13, 0.41, 5);
        assert_eq!(s, 0.2);
        assert_eq!(t.len(), 3);
    }
}
