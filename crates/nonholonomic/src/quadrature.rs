//! Gauss–Legendre quadrature nodes and weights.

use nalgebra::DMatrix;

/// The 8-point Gauss–Legendre rule on [−1, 1] (exact for degree ≤ 15).
pub(crate) fn gauss_legendre_8() -> ([f64; 8], [f64; 8]) {
    let x = [
        -0.960_289_856_497_536_3,
        -0.796_666_477_413_626_7,
        -0.525_532_409_916_329,
        -0.183_434_642_495_649_8,
        0.183_434_642_495_649_8,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    let w = [
        0.101_228_536_290_376_3,
        0.222_381_034_453_374_5,
        0.313_706_645_877_887_3,
        0.362_683_783_378_362,
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_5,
        0.101_228_536_290_376_3,
    ];
    (x, w)
}

/// The `n`-point Gauss–Legendre rule on [−1, 1] (exact for degree ≤ 2n − 1):
/// nodes by Newton's method on Pₙ from Chebyshev-like starting values,
/// accurate to a few ulps for the sizes used here (n ≤ 64).
pub(crate) fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            // Pₙ(z) and Pₙ'(z) by Bonnet's recurrence.
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pm = if n == 1 { 1.0 } else { p0 };
            dp = nf * (z * pn - pm) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = -z;
        x[n - 1 - i] = z;
        let wi = 2.0 / ((1.0 - z * z) * dp * dp);
        w[i] = wi;
        w[n - 1 - i] = wi;
    }
    (x, w)
}

/// P₀(x), …, P_{len−1}(x) by Bonnet's recurrence
/// (k + 1)P_{k+1} = (2k + 1)x P_k − k P_{k−1}.
pub(crate) fn legendre_values(x: f64, out: &mut [f64]) {
    for k in 0..out.len() {
        out[k] = match k {
            0 => 1.0,
            1 => x,
            _ => {
                let kf = (k - 1) as f64;
                ((2.0 * kf + 1.0) * x * out[k - 1] - kf * out[k - 2]) / (kf + 1.0)
            }
        };
    }
}

/// The table P_k(x_i) of the nodes `x` of an n-point Gauss–Legendre rule:
/// entry (i, k), k = 0..n − 1, what [`partial_weights`] needs.
pub(crate) fn legendre_table(x: &[f64]) -> DMatrix<f64> {
    let n = x.len();
    let mut table = DMatrix::zeros(n, n);
    let mut row = vec![0.0; n];
    for (i, xi) in x.iter().enumerate() {
        legendre_values(*xi, &mut row);
        for (k, v) in row.iter().enumerate() {
            table[(i, k)] = *v;
        }
    }
    table
}

/// The weights Wᵢ(x) = ∫₋₁ˣ ℓᵢ of the Lagrange polynomials ℓᵢ of the
/// n-point Gauss–Legendre nodes (weights `w`, [`legendre_table`] `table`),
/// column s for x = `xs[s]`: Σᵢ Wᵢ(x) f(xᵢ) is ∫₋₁ˣ of the interpolant of f
/// at the nodes, exact for degree ≤ n − 1 and spectrally accurate for
/// smooth f. With ℓᵢ = Σₖ (2k + 1)/2 · wᵢ Pₖ(xᵢ) Pₖ (the rule is exact for
/// ℓᵢPₖ) and ∫₋₁ˣ Pₖ = (P_{k+1}(x) − P_{k−1}(x))/(2k + 1) for k ≥ 1,
///
/// ```text
/// Wᵢ(x) = wᵢ/2 · [x + 1 + Σ_{k=1}^{n−1} Pₖ(xᵢ)(P_{k+1}(x) − P_{k−1}(x))],
/// ```
///
/// so W(−1) = 0 and W(1) = w; one matrix product for all the xs.
pub(crate) fn partial_weights(w: &[f64], table: &DMatrix<f64>, xs: &[f64]) -> DMatrix<f64> {
    let n = w.len();
    let mut d = DMatrix::zeros(n, xs.len());
    for (s, &x) in xs.iter().enumerate() {
        legendre_integrals(x, d.column_mut(s).as_mut_slice());
    }
    let mut out = table * d;
    scale_rows_by_half(&mut out, w);
    out
}

/// Row i of `m` times wᵢ/2 (the diag(w/2) of [`partial_weights`]).
fn scale_rows_by_half(m: &mut DMatrix<f64>, w: &[f64]) {
    for (i, wi) in w.iter().enumerate() {
        m.row_mut(i).scale_mut(0.5 * wi);
    }
}

/// The vector d(x) of [`partial_weights`] — W(x) = diag(w/2)·P·d(x) with
/// P = [`legendre_table`], d₀ = x + 1, dₖ = P_{k+1}(x) − P_{k−1}(x) — into
/// `out` (n values): O(n) per x, so that
/// Σᵢ Wᵢ(x) fᵢ = (fᵀ diag(w/2) P)·d(x) costs O(n) per x once the Legendre
/// coefficients fᵀ diag(w/2) P of the values f are known.
pub(crate) fn legendre_integrals(x: f64, out: &mut [f64]) {
    // P_{k+1} = ((2k + 1) x P_k − k P_{k−1})/(k + 1), run along with d.
    let Some(first) = out.first_mut() else {
        return;
    };
    *first = x + 1.0;
    let (mut below, mut at) = (1.0, x);
    for (k, o) in out.iter_mut().enumerate().skip(1) {
        let kf = k as f64;
        let above = ((2.0 * kf + 1.0) * x * at - kf * below) / (kf + 1.0);
        *o = above - below;
        (below, at) = (at, above);
    }
}

/// diag(w/2)·P: [`partial_weights`] is this times the d(x) of
/// [`legendre_integrals`].
pub(crate) fn weights_of_shapes(w: &[f64], table: &DMatrix<f64>) -> DMatrix<f64> {
    let mut a = table.clone();
    scale_rows_by_half(&mut a, w);
    a
}

#[cfg(test)]
mod tests {
    #[test]
    fn gauss_legendre_matches_the_8_point_table_and_integrates_polynomials() {
        let (x8, w8) = super::gauss_legendre_8();
        let (x, w) = super::gauss_legendre(8);
        for i in 0..8 {
            assert!((x[i] - x8[i]).abs() < 1e-15 && (w[i] - w8[i]).abs() < 1e-15);
        }
        for n in [1, 5, 16, 33, 64] {
            let (x, w) = super::gauss_legendre(n);
            for d in 0..2 * n {
                let q: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(d as i32)).sum();
                let exact = if d % 2 == 1 {
                    0.0
                } else {
                    2.0 / (d as f64 + 1.0)
                };
                assert!(
                    (q - exact).abs() < 1e-14,
                    "n = {n}, degree {d}: {q} vs {exact}"
                );
            }
        }
    }

    /// ∫₋₁ˣ of a polynomial of degree < n from its values at the nodes, at
    /// interior points and at the ends, and of cos 3x to rounding from 24
    /// nodes (the fewest the quadrature map gives a 2-harmonic basis).
    #[test]
    fn partial_weights_integrate_the_interpolant() {
        for n in [4, 8, 16, 24, 64, 96] {
            let (x, w) = super::gauss_legendre(n);
            let table = super::legendre_table(&x);
            let xs = [-1.0, -0.999, -0.3, 0.0, 0.41, 0.998, 1.0];
            let all = super::partial_weights(&w, &table, &xs);
            for (s, &xe) in xs.iter().enumerate() {
                let wt: Vec<f64> = all.column(s).iter().copied().collect();
                for d in 0..n.min(20) {
                    let q: f64 = x.iter().zip(&wt).map(|(x, w)| w * x.powi(d as i32)).sum();
                    let exact =
                        (xe.powi(d as i32 + 1) - (-1.0f64).powi(d as i32 + 1)) / (d as f64 + 1.0);
                    assert!(
                        (q - exact).abs() < 1e-14,
                        "n = {n}, degree {d}, x = {xe}: {q} vs {exact}"
                    );
                }
                if n >= 24 {
                    let q: f64 = x.iter().zip(&wt).map(|(x, w)| w * (3.0 * x).cos()).sum();
                    let exact = ((3.0 * xe).sin() - (-3.0f64).sin()) / 3.0;
                    assert!((q - exact).abs() < 1e-14, "n = {n}, cos at {xe}");
                }
            }
            let end = all.column(xs.len() - 1);
            assert!(end.iter().zip(&w).all(|(a, b)| (a - b).abs() < 1e-15));
        }
    }
}
