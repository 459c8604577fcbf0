//! Piecewise-constant and piecewise-linear controls on a uniform grid.

use super::Basis;

/// Normalized indicators φₖ = 1/√h on [kh, (k+1)h), h = T/N.
#[derive(Debug, Clone)]
pub struct PiecewiseConstant {
    horizon: f64,
    segments: usize,
}

impl PiecewiseConstant {
    /// `segments` intervals on [0, `horizon`].
    pub fn new(horizon: f64, segments: usize) -> Self {
        Self { horizon, segments }
    }
}

fn interval(t: f64, horizon: f64, n: usize) -> (usize, f64) {
    let h = horizon / n as f64;
    let k = ((t / h).floor().max(0.0) as usize).min(n - 1);
    (k, t - k as f64 * h)
}

impl Basis for PiecewiseConstant {
    fn cache_key(&self) -> Option<String> {
        super::builtin_key(self)
    }
    fn name(&self) -> &'static str {
        "piecewise-constant"
    }
    fn len(&self) -> usize {
        self.segments
    }
    fn horizon(&self) -> f64 {
        self.horizon
    }
    fn eval(&self, t: f64, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let (k, _) = interval(t, self.horizon, self.segments);
        out[k] = (self.segments as f64 / self.horizon).sqrt();
    }
    fn integral(&self, t: f64, out: &mut [f64]) {
        let h = self.horizon / self.segments as f64;
        let c = (self.segments as f64 / self.horizon).sqrt();
        for (k, o) in out.iter_mut().enumerate() {
            *o = c * (t - k as f64 * h).clamp(0.0, h);
        }
    }
    fn breakpoints(&self) -> Vec<f64> {
        let h = self.horizon / self.segments as f64;
        (1..self.segments).map(|k| k as f64 * h).collect()
    }
}

/// Continuous piecewise-linear controls: the N + 1 hat functions of a uniform
/// grid, orthonormalized as φ̃ = L⁻¹ φ where L Lᵀ is their (tridiagonal) Gram
/// matrix, so that energy = |λ|². [`PiecewiseLinear::nodal_values`] maps the
/// coefficients back to the control's values at the nodes.
#[derive(Debug, Clone)]
pub struct PiecewiseLinear {
    horizon: f64,
    segments: usize,
    /// Lower-triangular Cholesky factor of the hat Gram matrix, row-major.
    chol: Vec<f64>,
}

impl PiecewiseLinear {
    /// `segments` intervals on [0, `horizon`].
    pub fn new(horizon: f64, segments: usize) -> Self {
        let n = segments + 1;
        let h = horizon / segments as f64;
        // Gram of hats: h/3 at the two ends, 2h/3 inside, h/6 off the diagonal.
        let mut g = vec![0.0; n * n];
        for i in 0..n {
            g[i * n + i] = if i == 0 || i == n - 1 {
                h / 3.0
            } else {
                2.0 * h / 3.0
            };
            if i + 1 < n {
                g[i * n + i + 1] = h / 6.0;
                g[(i + 1) * n + i] = h / 6.0;
            }
        }
        let mut l = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
                l[i * n + j] = if i == j {
                    (g[i * n + i] - s).sqrt()
                } else {
                    (g[i * n + j] - s) / l[j * n + j]
                };
            }
        }
        Self {
            horizon,
            segments,
            chol: l,
        }
    }

    /// Values of the control at the N + 1 nodes for coefficients `lambda` of
    /// one input: c = L⁻ᵀ λ.
    pub fn nodal_values(&self, lambda: &[f64]) -> Vec<f64> {
        let n = self.segments + 1;
        let l = &self.chol;
        let mut c = lambda.to_vec();
        for i in (0..n).rev() {
            let s: f64 = ((i + 1)..n).map(|k| l[k * n + i] * c[k]).sum();
            c[i] = (c[i] - s) / l[i * n + i];
        }
        c
    }
}

impl Basis for PiecewiseLinear {
    fn cache_key(&self) -> Option<String> {
        super::builtin_key(self)
    }
    fn name(&self) -> &'static str {
        "piecewise-linear"
    }
    fn len(&self) -> usize {
        self.segments + 1
    }
    fn horizon(&self) -> f64 {
        self.horizon
    }
    fn eval(&self, t: f64, out: &mut [f64]) {
        let n = self.segments + 1;
        let h = self.horizon / self.segments as f64;
        let (k, s) = interval(t, self.horizon, self.segments);
        let x = (s / h).clamp(0.0, 1.0);
        // Hat values, then forward substitution L φ̃ = φ.
        out.iter_mut().for_each(|v| *v = 0.0);
        out[k] = 1.0 - x;
        out[k + 1] = x;
        let l = &self.chol;
        for i in 0..n {
            let s: f64 = (0..i).map(|j| l[i * n + j] * out[j]).sum();
            out[i] = (out[i] - s) / l[i * n + i];
        }
    }
    fn integral(&self, t: f64, out: &mut [f64]) {
        // Integrals of the hats (left half a²/2h, right half b − b²/2h), then
        // the same orthonormalization L φ̃ = φ as the values.
        let n = self.segments + 1;
        let h = self.horizon / self.segments as f64;
        for (i, o) in out.iter_mut().enumerate().take(n) {
            let mut v = 0.0;
            if i > 0 {
                let a = (t - (i as f64 - 1.0) * h).clamp(0.0, h);
                v += a * a / (2.0 * h);
            }
            if i + 1 < n {
                let b = (t - i as f64 * h).clamp(0.0, h);
                v += b - b * b / (2.0 * h);
            }
            *o = v;
        }
        let l = &self.chol;
        for i in 0..n {
            let s: f64 = (0..i).map(|j| l[i * n + j] * out[j]).sum();
            out[i] = (out[i] - s) / l[i * n + i];
        }
    }
    fn breakpoints(&self) -> Vec<f64> {
        let h = self.horizon / self.segments as f64;
        (1..self.segments).map(|k| k as f64 * h).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodal_values_invert_the_orthonormalization() {
        let b = PiecewiseLinear::new(2.0, 4);
        let lambda = [0.3, -1.0, 0.5, 2.0, 0.1];
        let c = b.nodal_values(&lambda);
        let mut phi = [0.0; 5];
        for (k, ck) in c.iter().enumerate() {
            b.eval(k as f64 * 0.5, &mut phi);
            let u: f64 = phi.iter().zip(&lambda).map(|(p, l)| p * l).sum();
            assert!((u - ck).abs() < 1e-12, "node {k}: {u} vs {ck}");
        }
    }
}
