//! Attitude utilities: unit quaternions (w, x, y, z), rotation matrices and
//! exponential coordinates z with R = Re·expm(ẑ) (design note chaplygin.md §1).

use nonholonomic::system::Scalar;

/// The rotation matrix of the quaternion q / |q| (body → spatial).
pub fn quat_to_matrix<S: Scalar>(q: &[S]) -> [[S; 3]; 3] {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let n2 = w * w + x * x + y * y + z * z;
    let s = S::from(2.0) / n2;
    let one = S::from(1.0);
    [
        [
            one - s * (y * y + z * z),
            s * (x * y - w * z),
            s * (x * z + w * y),
        ],
        [
            s * (x * y + w * z),
            one - s * (x * x + z * z),
            s * (y * z - w * x),
        ],
        [
            s * (x * z - w * y),
            s * (y * z + w * x),
            one - s * (x * x + y * y),
        ],
    ]
}

/// The Hamilton product p ⊗ q.
pub fn quat_mul<S: Scalar>(p: &[S; 4], q: &[S; 4]) -> [S; 4] {
    [
        p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
        p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
        p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
        p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
    ]
}

/// The conjugate (inverse of a unit quaternion).
pub fn quat_conj<S: Scalar>(q: &[S; 4]) -> [S; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// The unit quaternion of expm(ẑ) (rotation by |z| about z/|z|).
pub fn quat_exp(z: &[f64; 3]) -> [f64; 4] {
    let th = (z[0] * z[0] + z[1] * z[1] + z[2] * z[2]).sqrt();
    let (c, s) = ((0.5 * th).cos(), sinc_half(th));
    [c, s * z[0], s * z[1], s * z[2]]
}

/// sin(θ/2)/θ, with its series near 0.
fn sinc_half(th: f64) -> f64 {
    if th < 1e-4 {
        0.5 - th * th / 48.0
    } else {
        (0.5 * th).sin() / th
    }
}

/// Exponential coordinates z of the unit quaternion q (|z| ≤ π, the
/// shortest rotation: q and −q give the same z), generic so that the exact
/// Jacobian of an attitude error is available by AD.
pub fn quat_log<S: Scalar>(q: &[S; 4]) -> [S; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let sign = if q[0].re() < 0.0 { -1.0 } else { 1.0 };
    let w = q[0] * S::from(sign) / n;
    let v = [
        q[1] * S::from(sign) / n,
        q[2] * S::from(sign) / n,
        q[3] * S::from(sign) / n,
    ];
    let s2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    // z = 2 atan2(|v|, w) v/|v|; for small |v| the series 2/w (1 − t²/3 + t⁴/5), t = |v|/w.
    let factor = if s2.re() < 1e-12 {
        let t2 = s2 / (w * w);
        S::from(2.0) / w * (S::from(1.0) - t2 / S::from(3.0) + t2 * t2 / S::from(5.0))
    } else {
        let s = s2.sqrt();
        S::from(2.0) * s.atan2(w) / s
    };
    [factor * v[0], factor * v[1], factor * v[2]]
}

/// ‖RᵀR − I‖_max of a 3×3 matrix (orthogonality defect).
pub fn orthogonality_defect(r: &[[f64; 3]; 3]) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 =
                (0..3).map(|k| r[k][i] * r[k][j]).sum::<f64>() - if i == j { 1.0 } else { 0.0 };
            worst = worst.max(d.abs());
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_inverts_exp() {
        for z in [
            [0.3, -0.2, 0.5],
            [1e-9, 2e-9, -1e-9],
            [2.0, 1.0, -1.5],
            [0.0, 0.0, 0.0],
        ] {
            let q = quat_exp(&z);
            let back = quat_log(&q);
            for k in 0..3 {
                assert!((back[k] - z[k]).abs() < 1e-14, "{z:?} -> {back:?}");
            }
            let r = quat_to_matrix(&q);
            assert!(orthogonality_defect(&r) < 1e-15);
        }
    }

    #[test]
    fn matrix_matches_rodrigues() {
        // Rotation by π/2 about e3 maps e1 to e2.
        let q = quat_exp(&[0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let r = quat_to_matrix(&q);
        assert!((r[1][0] - 1.0).abs() < 1e-15 && r[0][0].abs() < 1e-15);
    }
}
