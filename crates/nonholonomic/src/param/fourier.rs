//! Orthonormal Fourier basis on [0, T] (design note src-manipulator.md §5).

use super::Basis;

/// φ₀ = 1/√T, φ_{2j−1} = √(2/T) sin(2πjt/T), φ_{2j} = √(2/T) cos(2πjt/T),
/// j = 1..nh: 2·nh + 1 functions, orthonormal in L²(0, T).
///
/// ```
/// use nonholonomic::param::{Basis, Fourier};
/// let b = Fourier::new(1.0, 2);
/// let mut phi = [0.0; 5];
/// b.eval(0.0, &mut phi);
/// assert_eq!(phi[0], 1.0);
/// assert!((phi[2] - 2f64.sqrt()).abs() < 1e-15); // cos term at t = 0
/// ```
#[derive(Debug, Clone)]
pub struct Fourier {
    horizon: f64,
    harmonics: usize,
    /// 1/√T, √(2/T), 2π/T.
    c0: f64,
    c: f64,
    omega: f64,
}

impl Fourier {
    /// Basis with `harmonics` harmonics on [0, `horizon`].
    pub fn new(horizon: f64, harmonics: usize) -> Self {
        Self {
            horizon,
            harmonics,
            c0: 1.0 / horizon.sqrt(),
            c: (2.0 / horizon).sqrt(),
            omega: 2.0 * std::f64::consts::PI / horizon,
        }
    }
    /// Number of harmonics nh.
    pub fn harmonics(&self) -> usize {
        self.harmonics
    }
}

impl Basis for Fourier {
    fn cache_key(&self) -> Option<String> {
        super::builtin_key(self)
    }
    fn name(&self) -> &'static str {
        "fourier"
    }
    fn len(&self) -> usize {
        2 * self.harmonics + 1
    }
    fn horizon(&self) -> f64 {
        self.horizon
    }
    fn eval(&self, t: f64, out: &mut [f64]) {
        out[0] = self.c0;
        let c = self.c;
        multiples(self.omega * t, self.harmonics, |j, s, co| {
            out[2 * j - 1] = c * s;
            out[2 * j] = c * co;
        });
    }
    fn integral(&self, t: f64, out: &mut [f64]) {
        out[0] = self.c0 * t;
        // With x = jωt: ∫ sin = (1 − cos x)/ωⱼ = 2 sin²(x/2)/ωⱼ (no
        // cancellation near t = 0), ∫ cos = sin x/ωⱼ = 2 sin(x/2)cos(x/2)/ωⱼ,
        // from the multiples of h = ωt/2: one sin_cos per call instead of
        // two sines per harmonic (tabulating the quadrature rules of the
        // constrained planner's moving samples spent 60 % of its time in
        // the sines; perf, unicycle around a disc).
        let (c, omega) = (self.c, self.omega);
        multiples(0.5 * omega * t, self.harmonics, |j, s, co| {
            let wj = j as f64 * omega;
            out[2 * j - 1] = c * 2.0 * s * s / wj;
            out[2 * j] = c * 2.0 * s * co / wj;
        });
    }
}

/// sin(jx), cos(jx) for j = 1..=n, passed to `f(j, sin, cos)`, by the
/// angle-addition recurrence refreshed exactly every fourth multiple (the
/// rounding error stays at the 1e-16 level).
fn multiples(x: f64, n: usize, mut f: impl FnMut(usize, f64, f64)) {
    let (s1, c1) = x.sin_cos();
    let (mut s, mut co) = (s1, c1);
    for j in 1..=n {
        if j > 1 {
            if j % 4 == 0 {
                (s, co) = (j as f64 * x).sin_cos();
            } else {
                (s, co) = (s * c1 + co * s1, co * c1 - s * s1);
            }
        }
        f(j, s, co);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The recurrences of `eval` and `integral` against one sine per value,
    /// for many harmonics (several refreshes) and t near 0 (where ∫ sin is
    /// tiny and must keep its relative accuracy).
    #[test]
    fn recurrences_match_direct_sines() {
        let b = Fourier::new(1.7, 13);
        let (mut phi, mut int) = (vec![0.0; b.len()], vec![0.0; b.len()]);
        for t in [0.0, 1e-9, 1e-4, 0.0123, 0.5, 0.98, 1.2345, 1.7] {
            b.eval(t, &mut phi);
            b.integral(t, &mut int);
            for j in 1..=13 {
                let wj = j as f64 * b.omega;
                let x = wj * t;
                let ds = b.c * 2.0 * (0.5 * x).sin().powi(2) / wj;
                let dc = b.c * x.sin() / wj;
                // The reference's own argument is rounded by ~ε·x.
                let arg = 4e-16 * x + 2e-15;
                let e = |a: f64, b: f64| (a - b).abs();
                assert!(e(phi[2 * j - 1], b.c * x.sin()) < b.c * arg, "t {t} j {j}");
                assert!(e(phi[2 * j], b.c * x.cos()) < b.c * arg, "t {t} j {j}");
                let rel = 4e-15 * ds + b.c / wj * 4e-16 * x * x.min(1.0);
                assert!(e(int[2 * j - 1], ds) <= rel, "t {t} j {j}");
                assert!(
                    e(int[2 * j], dc) <= b.c / wj * arg * x.min(1.0),
                    "t {t} j {j}"
                );
            }
        }
    }
}
