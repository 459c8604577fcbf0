//! Small dense linear algebra generic over the AD scalar (nested duals do not
//! implement nalgebra's `RealField`, so the few operations the model needs are
//! written out here on fixed-size arrays: no allocation in the vector field).

use nonholonomic::system::Scalar;

/// Largest number of actuators of a model.
pub const MAX_ACTUATORS: usize = 6;
/// Largest dimension of the generalized velocity (ω, ṙ).
pub const MAX_DIM: usize = 3 + MAX_ACTUATORS;

/// A 3-vector.
pub type V3<S> = [S; 3];

#[inline]
pub fn v3<S: Scalar>(v: &[f64; 3]) -> V3<S> {
    [S::from(v[0]), S::from(v[1]), S::from(v[2])]
}

#[inline]
pub fn zero3<S: Scalar>() -> V3<S> {
    [S::from(0.0); 3]
}

#[inline]
pub fn cross<S: Scalar>(a: &V3<S>, b: &V3<S>) -> V3<S> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub fn dot<S: Scalar>(a: &V3<S>, b: &V3<S>) -> S {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn add<S: Scalar>(a: &V3<S>, b: &V3<S>) -> V3<S> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub fn sub<S: Scalar>(a: &V3<S>, b: &V3<S>) -> V3<S> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub fn scale<S: Scalar>(c: S, a: &V3<S>) -> V3<S> {
    [c * a[0], c * a[1], c * a[2]]
}

#[inline]
pub fn mat_vec<S: Scalar>(m: &[[S; 3]; 3], v: &V3<S>) -> V3<S> {
    [dot(&m[0], v), dot(&m[1], v), dot(&m[2], v)]
}

/// The matrix u^ v^ = v uᵀ − (u·v) I (so that (u^ v^) w = u × (v × w)).
pub fn hat_hat<S: Scalar>(u: &V3<S>, v: &V3<S>) -> [[S; 3]; 3] {
    let uv = dot(u, v);
    let mut m = [[S::from(0.0); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = v[i] * u[j];
        }
        m[i][i] -= uv;
    }
    m
}

/// Solve A X = B in place for a symmetric positive definite A (d × d) and
/// `k` right-hand sides stored as columns `b[c][row]`, by Cholesky. Returns
/// `false` (leaving garbage) when A is not positive definite.
pub fn cholesky_solve<S: Scalar, const K: usize>(
    a: &mut [[S; MAX_DIM]; MAX_DIM],
    d: usize,
    b: &mut [[S; MAX_DIM]; K],
    k: usize,
) -> bool {
    // A = L Lᵀ, L stored in the lower triangle of `a`; the reciprocals of
    // its diagonal are kept, so that every division below is a product (in
    // the vector duals of the state Jacobian a division costs several
    // products: the exact Chaplygin planner 233 → 217 M instructions).
    let d = d.min(MAX_DIM);
    let mut inv = [S::from(0.0); MAX_DIM];
    for j in 0..d {
        let mut s = a[j][j];
        for p in 0..j {
            s -= a[j][p] * a[j][p];
        }
        if s.re().is_nan() || s.re() <= 0.0 {
            return false;
        }
        let l = s.sqrt();
        a[j][j] = l;
        inv[j] = l.recip();
        for i in j + 1..d {
            let mut t = a[i][j];
            for p in 0..j {
                t -= a[i][p] * a[j][p];
            }
            a[i][j] = t * inv[j];
        }
    }
    for col in b.iter_mut().take(k) {
        for i in 0..d {
            let mut t = col[i];
            for p in 0..i {
                t -= a[i][p] * col[p];
            }
            col[i] = t * inv[i];
        }
        for i in (0..d).rev() {
            let mut t = col[i];
            for p in i + 1..d {
                t -= a[p][i] * col[p];
            }
            col[i] = t * inv[i];
        }
    }
    true
}
