//! Dense strictly convex quadratic programs with equality and inequality
//! constraints, solved as in Lawson & Hanson (1974, ch. 23) and Kraft's
//! SLSQP: the QP
//!
//! ```text
//! min ½ dᵀHd + fᵀd   s.t.   A d = b,   C d ≥ h        (H ≻ 0)
//! ```
//!
//! becomes, with H = LLᵀ and y = Lᵀd + L⁻¹f, the least-distance problem
//! min ½|y|² s.t. Â y = b̂, Ĉ y ≥ ĥ (Â = AL⁻ᵀ, b̂ = b + AH⁻¹f, Ĉ = CL⁻ᵀ,
//! ĥ = h + CH⁻¹f); the equalities are eliminated by a QR factorization
//! Âᵀ = [Y Z][R; 0] (y = Ya + Zw, Rᵀa = b̂), and the remaining LDP
//! min |w|² s.t. E w ≥ g (E = ĈZ, g = ĥ − ĈYa) is solved through the
//! non-negative least-squares problem min ‖[Eᵀ; gᵀ]u − e_{r+1}‖, u ≥ 0
//! (Lawson–Hanson NNLS, an active-set method that terminates finitely): with
//! the residual ρ = [Eᵀ; gᵀ]u − e_{r+1}, the LDP is infeasible iff ρ = 0, and
//! otherwise w = −ρ₁..ᵣ/ρᵣ₊₁ and the inequality multipliers are
//! π = u/(1 − gᵀu) (w = Eᵀπ, π ≥ 0, complementary).

use nalgebra::{DMatrix, DVector};

/// Why a QP has no solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum QpFailure {
    /// H is not positive definite.
    NotConvex,
    /// The equality constraints are rank deficient.
    DependentEqualities,
    /// The constraints are inconsistent.
    Infeasible,
}

/// The solution d with the multipliers: Hd + f + Aᵀμ − Cᵀπ = 0, π ≥ 0,
/// πᵢ(Cd − h)ᵢ = 0.
#[derive(Debug, Clone)]
pub(crate) struct QpSolution {
    pub d: DVector<f64>,
    pub mu: DVector<f64>,
    pub pi: DVector<f64>,
}

/// The least-norm step: min ½|d|² s.t. A d = b, C d ≥ hv (the QP of the
/// module docs with H = I, f = 0).
pub(crate) fn least_norm(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &DMatrix<f64>,
    hv: &DVector<f64>,
) -> Result<QpSolution, QpFailure> {
    let p = a.ncols().max(c.ncols());
    solve(&DMatrix::identity(p, p), &DVector::zeros(p), a, b, c, hv)
}

/// Solve the QP of the module docs by constraint generation: the QP on a
/// working set of inequality rows (those violated or nearly active at
/// d = 0, γᵢ = −hᵢ small), enlarged by the rows its solution violates until
/// it violates none. The last solution is the full QP's (its KKT
/// conditions hold with πᵢ = 0 for the rows left out), and an infeasible
/// subset means an infeasible QP. A constrained plan samples every
/// constraint at ~30 times, of which a handful are ever active: on T02
/// (216 rows) the full solve was 21 % of the plan (perf).
pub(crate) fn solve(
    h: &DMatrix<f64>,
    f: &DVector<f64>,
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &DMatrix<f64>,
    hv: &DVector<f64>,
) -> Result<QpSolution, QpFailure> {
    let m = c.nrows();
    if m <= SCREEN_ROWS {
        return solve_all(h, f, a, b, c, hv);
    }
    let scale = 1.0 + hv.amax();
    let near = 1e-2 * scale;
    let mut working: Vec<usize> = (0..m).filter(|&i| hv[i] > -near).collect();
    loop {
        let cs = c.select_rows(working.iter());
        let hs = DVector::from_iterator(working.len(), working.iter().map(|&i| hv[i]));
        let sol = solve_all(h, f, a, b, &cs, &hs)?;
        let slack = c * &sol.d - hv;
        let tol = 1e-12 * scale;
        let mut in_set = vec![false; m];
        working.iter().for_each(|&i| in_set[i] = true);
        let violated: Vec<usize> = (0..m).filter(|&i| !in_set[i] && slack[i] < -tol).collect();
        if violated.is_empty() {
            let mut pi = DVector::zeros(m);
            for (k, &i) in working.iter().enumerate() {
                pi[i] = sol.pi[k];
            }
            return Ok(QpSolution {
                d: sol.d,
                mu: sol.mu,
                pi,
            });
        }
        working.extend(violated);
        working.sort_unstable();
    }
}

/// QPs with at most this many inequality rows are solved on all of them.
const SCREEN_ROWS: usize = 24;

/// Solve the QP of the module docs on all its rows.
fn solve_all(
    h: &DMatrix<f64>,
    f: &DVector<f64>,
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &DMatrix<f64>,
    hv: &DVector<f64>,
) -> Result<QpSolution, QpFailure> {
    let p = h.nrows();
    let k = a.nrows();
    let chol = h.clone().cholesky().ok_or(QpFailure::NotConvex)?;
    let l = chol.l();
    // M L⁻ᵀ = (L⁻¹ Mᵀ)ᵀ.
    let right_inv = |m: &DMatrix<f64>| -> Option<DMatrix<f64>> {
        if m.nrows() == 0 {
            return Some(DMatrix::zeros(0, p));
        }
        l.solve_lower_triangular(&m.transpose())
            .map(|x| x.transpose())
    };
    let hinv_f = chol.solve(f);
    let a_hat = right_inv(a).ok_or(QpFailure::NotConvex)?;
    let c_hat = right_inv(c).ok_or(QpFailure::NotConvex)?;
    let b_hat = b + a * &hinv_f;
    let h_hat = hv + c * &hinv_f;
    // Equalities: y = Y a + Z w.
    let (ya, z) = if k == 0 {
        (DVector::zeros(p), DMatrix::identity(p, p))
    } else {
        if k > p {
            return Err(QpFailure::DependentEqualities);
        }
        let qr = a_hat.transpose().qr();
        let r = qr.r();
        let mut qt = DMatrix::identity(p, p);
        qr.q_tr_mul(&mut qt);
        let q = qt.transpose();
        let diag = r.diagonal();
        let rmax = diag.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let rmin = diag.iter().fold(f64::INFINITY, |m, v| m.min(v.abs()));
        if !(rmax > 0.0 && rmin > 1e-13 * rmax) {
            return Err(QpFailure::DependentEqualities);
        }
        let av = r
            .transpose()
            .solve_lower_triangular(&b_hat)
            .ok_or(QpFailure::DependentEqualities)?;
        let y = q.columns(0, k).into_owned();
        (y * av, q.columns(k, p - k).into_owned())
    };
    let e = &c_hat * &z;
    let g = &h_hat - &c_hat * &ya;
    let (w, pi) = ldp(&e, &g)?;
    let y = ya + &z * w;
    let d = l
        .transpose()
        .solve_upper_triangular(&y)
        .ok_or(QpFailure::NotConvex)?
        - &hinv_f;
    // μ from the stationarity Aᵀμ = −(Hd + f − Cᵀπ) (least squares).
    let mu = if k == 0 {
        DVector::zeros(0)
    } else {
        let rhs = -(h * &d + f - c.transpose() * &pi);
        a.transpose()
            .svd(true, true)
            .solve(&rhs, 1e-14)
            .map_err(|_| QpFailure::DependentEqualities)?
    };
    Ok(QpSolution { d, mu, pi })
}

/// min |w|² s.t. E w ≥ g, by NNLS; returns w and the multipliers π.
fn ldp(e: &DMatrix<f64>, g: &DVector<f64>) -> Result<(DVector<f64>, DVector<f64>), QpFailure> {
    let (m, r) = e.shape();
    if m == 0 || g.iter().all(|v| *v <= 0.0) {
        return Ok((DVector::zeros(r), DVector::zeros(m)));
    }
    // G = [Eᵀ; gᵀ], (r + 1) × m; target e_{r+1}.
    let mut gm = DMatrix::zeros(r + 1, m);
    gm.view_mut((0, 0), (r, m)).copy_from(&e.transpose());
    gm.row_mut(r).copy_from(&g.transpose());
    let mut target = DVector::zeros(r + 1);
    target[r] = 1.0;
    let u = nnls(&gm, &target);
    let rho = &gm * &u - &target;
    let scale = 1.0 + g.amax();
    if rho.norm() <= 1e-12 * scale || rho[r].abs() <= 1e-14 {
        return Err(QpFailure::Infeasible);
    }
    let w = rho.rows(0, r) / (-rho[r]);
    let pi = &u / (-rho[r]);
    Ok((w.into_owned(), pi))
}

/// Lawson–Hanson non-negative least squares: argmin ‖G u − t‖, u ≥ 0.
fn nnls(g: &DMatrix<f64>, t: &DVector<f64>) -> DVector<f64> {
    let (rows, n) = g.shape();
    let mut x = DVector::zeros(n);
    let mut passive = vec![false; n];
    // Columns that failed to enter (rounding) since the last successful entry.
    let mut excluded = vec![false; n];
    let gmax = g.amax().max(1e-300);
    let tol = 1e-13 * gmax * (rows.max(n) as f64) * (1.0 + t.amax());
    let ls = |set: &[usize]| -> DVector<f64> {
        let mut sub = DMatrix::zeros(rows, set.len());
        for (c, &j) in set.iter().enumerate() {
            sub.set_column(c, &g.column(j));
        }
        least_squares(sub, t)
    };
    for _outer in 0..3 * n + 10 {
        let w = g.tr_mul(&(t - g * &x));
        let next = (0..n)
            .filter(|&j| !passive[j] && !excluded[j] && w[j] > tol)
            .max_by(|&a, &b| w[a].total_cmp(&w[b]));
        let Some(j) = next else { break };
        passive[j] = true;
        let mut first = true;
        for _inner in 0..3 * n + 10 {
            let set: Vec<usize> = (0..n).filter(|&i| passive[i]).collect();
            let zs = ls(&set);
            if zs.iter().all(|v| *v > 0.0) {
                x.fill(0.0);
                for (c, &i) in set.iter().enumerate() {
                    x[i] = zs[c];
                }
                excluded.iter_mut().for_each(|e| *e = false);
                break;
            }
            // The column just added gets a non-positive coefficient only by
            // rounding (w_j > 0 implies a positive one): it does not enter.
            let pos = set.iter().position(|&i| i == j);
            if first && pos.is_some_and(|p| zs[p] <= 0.0) {
                passive[j] = false;
                excluded[j] = true;
                break;
            }
            first = false;
            let mut alpha = 1.0_f64;
            for (c, &i) in set.iter().enumerate() {
                if zs[c] <= 0.0 {
                    let denom = x[i] - zs[c];
                    alpha = alpha.min(if denom > 0.0 { x[i] / denom } else { 0.0 });
                }
            }
            for (c, &i) in set.iter().enumerate() {
                x[i] += alpha * (zs[c] - x[i]);
                if x[i] <= 0.0 || (zs[c] <= 0.0 && x[i] <= 1e-15 * (1.0 + zs[c].abs())) {
                    x[i] = 0.0;
                    passive[i] = false;
                }
            }
        }
    }
    x
}

/// argmin ‖A z − t‖ by Householder QR when A has full column rank (the
/// usual case of the NNLS passive set), else by the SVD with a relative
/// cutoff of 1e-13: the SVD on every NNLS step was 11 % of a constrained
/// plan (callgrind, the unicycle doorway), the QR costs a fraction of it.
fn least_squares(a: DMatrix<f64>, t: &DVector<f64>) -> DVector<f64> {
    let (rows, k) = a.shape();
    if k == 0 {
        return DVector::zeros(0);
    }
    if k <= rows {
        let qr = a.clone().qr();
        let r = qr.r();
        let diag = r.diagonal();
        let rmax = diag.amax();
        if rmax > 0.0 && diag.iter().all(|v| v.abs() > 1e-12 * rmax) {
            let mut qt = t.clone();
            qr.q_tr_mul(&mut qt);
            if let Some(z) = r.solve_upper_triangular(&qt.rows(0, k).into_owned()) {
                return z;
            }
        }
    }
    a.svd(true, true)
        .solve(t, 1e-13)
        .unwrap_or_else(|_| DVector::zeros(k))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_constrained_projection() {
        // min ½|d − (2, −3)|² s.t. d₁ ≤ 1, d₂ ≥ −1: d = (1, −1), π = (1, 2).
        let h = DMatrix::identity(2, 2);
        let f = DVector::from_vec(vec![-2.0, 3.0]);
        let a = DMatrix::zeros(0, 2);
        let b = DVector::zeros(0);
        let c = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, 1.0]);
        let hv = DVector::from_vec(vec![-1.0, -1.0]);
        let s = solve(&h, &f, &a, &b, &c, &hv).expect("feasible");
        assert!((s.d[0] - 1.0).abs() < 1e-12 && (s.d[1] + 1.0).abs() < 1e-12);
        assert!((s.pi[0] - 1.0).abs() < 1e-12 && (s.pi[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn equality_and_inequality() {
        // min d₁² + 2d₂² + d₃² s.t. d₁ + d₂ + d₃ = 3, d₁ ≥ 2.
        let h = DMatrix::from_diagonal(&DVector::from_vec(vec![2.0, 4.0, 2.0]));
        let f = DVector::zeros(3);
        let a = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        let b = DVector::from_vec(vec![3.0]);
        let c = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
        let hv = DVector::from_vec(vec![2.0]);
        let s = solve(&h, &f, &a, &b, &c, &hv).expect("feasible");
        // With d₁ = 2: min 2d₂² + d₃² s.t. d₂ + d₃ = 1 → d₂ = 1/3, d₃ = 2/3.
        assert!((s.d[0] - 2.0).abs() < 1e-12, "{}", s.d);
        assert!((s.d[1] - 1.0 / 3.0).abs() < 1e-12 && (s.d[2] - 2.0 / 3.0).abs() < 1e-12);
        // Stationarity: Hd + Aᵀμ − Cᵀπ = 0.
        let r = &h * &s.d + a.transpose() * &s.mu - c.transpose() * &s.pi;
        assert!(r.amax() < 1e-12, "{r}");
        assert!(s.pi[0] > 0.0);
    }

    #[test]
    fn inconsistent_constraints_are_infeasible() {
        let h = DMatrix::identity(1, 1);
        let f = DVector::zeros(1);
        let c = DMatrix::from_row_slice(2, 1, &[1.0, -1.0]);
        let hv = DVector::from_vec(vec![1.0, 0.0]);
        let r = solve(&h, &f, &DMatrix::zeros(0, 1), &DVector::zeros(0), &c, &hv);
        assert_eq!(r.err(), Some(QpFailure::Infeasible));
    }

    #[test]
    fn the_screened_solve_is_the_full_solve() {
        // 60 rows, a few far from active at d = 0 that the unconstrained
        // step would violate, so the working set must grow.
        let p = 4;
        let h = DMatrix::from_fn(p, p, |i, j| if i == j { 3.0 } else { 0.5 });
        let f = DVector::from_vec(vec![-4.0, 2.0, -1.0, 3.0]);
        let a = DMatrix::from_row_slice(1, p, &[1.0, 1.0, 0.0, 0.0]);
        let b = DVector::from_vec(vec![0.5]);
        let m = 60;
        let c = DMatrix::from_fn(m, p, |i, j| ((i * 7 + j * 3) % 11) as f64 / 5.0 - 1.0);
        let hv = DVector::from_fn(m, |i, _| -0.5 - (i % 9) as f64);
        let screened = solve(&h, &f, &a, &b, &c, &hv).expect("feasible");
        let full = solve_all(&h, &f, &a, &b, &c, &hv).expect("feasible");
        assert!(
            (&screened.d - &full.d).amax() < 1e-12,
            "{} {}",
            screened.d,
            full.d
        );
        assert!((&screened.pi - &full.pi).amax() < 1e-10);
        assert!(full.pi.iter().filter(|v| **v > 0.0).count() >= 1);
        // It is not the unconstrained step: some far row binds.
        let free =
            solve_all(&h, &f, &a, &b, &DMatrix::zeros(0, p), &DVector::zeros(0)).expect("feasible");
        assert!((&free.d - &full.d).amax() > 1e-3);
    }

    #[test]
    fn least_squares_by_qr_and_by_svd_agree() {
        let a = DMatrix::from_fn(6, 3, |i, j| {
            ((i * 5 + j * 7) % 9) as f64 - 4.0 + 0.1 * j as f64
        });
        let t = DVector::from_fn(6, |i, _| (i as f64).sin());
        let z = least_squares(a.clone(), &t);
        let svd = a
            .clone()
            .svd(true, true)
            .solve(&t, 1e-13)
            .expect("solvable");
        assert!((&z - &svd).amax() < 1e-12, "{z} {svd}");
        // Normal equations hold: Aᵀ(Az − t) = 0.
        assert!((a.transpose() * (&a * &z - &t)).amax() < 1e-12);
        // A rank-deficient A (two equal columns) falls back to the SVD's
        // minimum-norm solution.
        let mut d = a.clone();
        let c0 = d.column(0).into_owned();
        d.set_column(1, &c0);
        let z = least_squares(d.clone(), &t);
        let svd = d.svd(true, true).solve(&t, 1e-13).expect("solvable");
        assert!((&z - &svd).amax() < 1e-10, "{z} {svd}");
    }

    #[test]
    fn many_redundant_rows() {
        // d ≥ 1 − k/100 for k = 0..200 (one binding, the rest redundant).
        let m = 200;
        let h = DMatrix::identity(1, 1);
        let c = DMatrix::from_element(m, 1, 1.0);
        let hv = DVector::from_iterator(m, (0..m).map(|k| 1.0 - k as f64 / 100.0));
        let s = solve(
            &h,
            &DVector::zeros(1),
            &DMatrix::zeros(0, 1),
            &DVector::zeros(0),
            &c,
            &hv,
        )
        .expect("feasible");
        assert!((s.d[0] - 1.0).abs() < 1e-12);
    }
}
