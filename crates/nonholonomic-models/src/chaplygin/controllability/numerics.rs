//! Small numerics of the analysis: the determinant of the Appendix 8.2 matrix
//! (nalgebra's LU with partial pivoting), the distance of a vector from a
//! span (nalgebra's SVD, rank-truncated), the elementwise helpers on the
//! plain arrays the model returns, and the deterministic attitude samples of
//! the three-rotor test (Sec. 5.1).

use nalgebra::{DMatrix, DVector};

pub(super) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(super) fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(super) fn normalized(v: &[f64; 3]) -> [f64; 3] {
    let l = norm(v);
    [v[0] / l, v[1] / l, v[2] / l]
}

/// The matrix whose columns are `columns`, each of length `rows`.
pub(super) fn column_matrix(columns: &[Vec<f64>], rows: usize) -> DMatrix<f64> {
    DMatrix::from_fn(rows, columns.len(), |r, c| columns[c][r])
}

/// Determinant of a square matrix given by its columns (nalgebra's LU with
/// partial pivoting, at every size; 1 for the empty matrix).
pub fn determinant(columns: &[Vec<f64>]) -> f64 {
    column_matrix(columns, columns.len()).lu().determinant()
}

/// Euclidean distance of `b` from span(`vectors`): `b` less its projection
/// on the left singular vectors of the matrix `vectors` whose singular values exceed
/// `rank_tol`·(largest vector norm) (nalgebra's SVD; the projection is
/// applied twice, for orthogonality to working precision). |b| when no
/// direction is kept, NaN when the SVD does not converge.
pub fn span_residual(vectors: &[Vec<f64>], b: &[f64], rank_tol: f64) -> f64 {
    let scale = vectors.iter().map(|v| norm(v)).fold(0.0, f64::max);
    if vectors.is_empty() || scale == 0.0 {
        return norm(b);
    }
    let a = column_matrix(vectors, b.len());
    let Some(svd) = a.try_svd(true, false, 5.0 * f64::EPSILON, 10_000) else {
        return f64::NAN;
    };
    let Some(u) = svd.u else {
        return f64::NAN;
    };
    let kept: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&i| svd.singular_values[i] > rank_tol * scale)
        .collect();
    let basis = u.select_columns(&kept);
    let mut r = DVector::from_column_slice(b);
    for _ in 0..2 {
        r -= &basis * (basis.transpose() * &r);
    }
    r.norm()
}

/// A deterministic uniform generator (splitmix64) for the attitude samples.
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// A random unit vector (rejection sampling in the unit ball).
pub fn random_unit(state: &mut u64) -> [f64; 3] {
    loop {
        let v = [
            2.0 * uniform(state) - 1.0,
            2.0 * uniform(state) - 1.0,
            2.0 * uniform(state) - 1.0,
        ];
        let l = norm(&v);
        if l > 1e-3 && l <= 1.0 {
            return [v[0] / l, v[1] / l, v[2] / l];
        }
    }
}
