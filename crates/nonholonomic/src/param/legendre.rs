//! Orthonormal shifted Legendre polynomials on [0, T].

use super::Basis;

/// φₖ(t) = √((2k+1)/T) Pₖ(2t/T − 1), k = 0..=degree, orthonormal in L²(0, T).
#[derive(Debug, Clone)]
pub struct Legendre {
    horizon: f64,
    degree: usize,
}

impl Legendre {
    /// Polynomials of degree 0..=`degree` on [0, `horizon`].
    pub fn new(horizon: f64, degree: usize) -> Self {
        Self { horizon, degree }
    }
}

impl Basis for Legendre {
    fn cache_key(&self) -> Option<String> {
        super::builtin_key(self)
    }
    fn name(&self) -> &'static str {
        "legendre"
    }
    fn len(&self) -> usize {
        self.degree + 1
    }
    fn horizon(&self) -> f64 {
        self.horizon
    }
    fn eval(&self, t: f64, out: &mut [f64]) {
        let x = 2.0 * t / self.horizon - 1.0;
        // Bonnet's recurrence (k+1) P_{k+1} = (2k+1) x P_k − k P_{k−1}.
        let (mut p_prev, mut p) = (0.0, 1.0);
        for (k, o) in out.iter_mut().enumerate().take(self.degree + 1) {
            if k > 0 {
                let kf = (k - 1) as f64;
                let next = ((2.0 * kf + 1.0) * x * p - kf * p_prev) / (kf + 1.0);
                p_prev = p;
                p = next;
            }
            *o = ((2 * k + 1) as f64 / self.horizon).sqrt() * p;
        }
    }
    fn integral(&self, t: f64, out: &mut [f64]) {
        // (T/2)∫₋₁ˣ Pₖ = (T/2)(Pₖ₊₁(x) − Pₖ₋₁(x))/(2k+1), and (T/2)(x + 1) for k = 0.
        let x = 2.0 * t / self.horizon - 1.0;
        let mut p = vec![0.0; self.degree + 2];
        p[0] = 1.0;
        if self.degree + 2 > 1 {
            p[1] = x;
        }
        for k in 1..=self.degree {
            let kf = k as f64;
            p[k + 1] = ((2.0 * kf + 1.0) * x * p[k] - kf * p[k - 1]) / (kf + 1.0);
        }
        let half = 0.5 * self.horizon;
        for (k, o) in out.iter_mut().enumerate().take(self.degree + 1) {
            let s = if k == 0 {
                x + 1.0
            } else {
                (p[k + 1] - p[k - 1]) / (2 * k + 1) as f64
            };
            *o = ((2 * k + 1) as f64 / self.horizon).sqrt() * half * s;
        }
    }
}
