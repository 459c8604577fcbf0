//! Gauss–Legendre quadrature nodes and weights.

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
}
