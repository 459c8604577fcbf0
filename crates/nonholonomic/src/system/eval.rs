//! Evaluation of a system's velocity and its exact state Jacobian.

use std::cell::RefCell;

use nalgebra::{DMatrix, SVector};
use num_dual::{Derivative, Dual64, DualSVec64};

use super::ControlAffine;
use crate::error::{Result, check_positive, check_vector};

/// Directions per vector-dual pass of [`Evaluator::velocity_and_jacobian`].
const LANES: usize = 5;
/// A dual number carrying [`LANES`] directional derivatives.
type Lanes = DualSVec64<LANES>;
/// Directions per pass where the fields read more than [`LANES`]
/// coordinates: one pass for the Chaplygin robots' ten instead of two, whose
/// real parts (the whole model, in `f64`) were computed twice: the sphere's
/// translation from zero 329 → 303 M instructions, the top's 186 → 174 M.
const WIDE: usize = 10;
/// A dual number carrying [`WIDE`] directional derivatives.
type Wide = DualSVec64<WIDE>;
/// From this many coordinates the fields depend on, the Jacobian takes
/// vector-dual passes ([`LANES`] directions each, the real parts computed
/// once per pass) instead of one `Dual64` pass per coordinate.
const VECTOR_FROM: usize = 3;

/// Scratch buffers for evaluating q' = f(q) + G(q)u and A = ∂(f + Gu)/∂q.
///
/// The Jacobian is exact: forward-mode AD, one `Dual64` pass per state
/// coordinate, or several coordinates per vector-dual (`DualSVec64`) pass;
/// no finite differences.
pub struct Evaluator<'a, M: ?Sized> {
    sys: &'a M,
    /// nx, nu and the coordinates the fields depend on, read once: this is
    /// the innermost loop of every integration.
    n: usize,
    m: usize,
    dependent: Vec<usize>,
    scratch: RefCell<Scratch>,
}

struct Scratch {
    f: Vec<f64>,
    g: Vec<f64>,
    qd: Vec<Dual64>,
    fd: Vec<Dual64>,
    gd: Vec<Dual64>,
    qv: Vec<Lanes>,
    fv: Vec<Lanes>,
    gv: Vec<Lanes>,
    /// Empty unless the fields read more than [`LANES`] coordinates.
    qw: Vec<Wide>,
    fw: Vec<Wide>,
    gw: Vec<Wide>,
}

impl<'a, M: ControlAffine + ?Sized> Evaluator<'a, M> {
    /// New evaluator for `sys`.
    pub fn new(sys: &'a M) -> Self {
        let (n, m) = (sys.nx(), sys.nu());
        let dependent: Vec<usize> = (0..n).filter(|&k| sys.depends_on(k)).collect();
        let wide = if dependent.len() > LANES { n } else { 0 };
        Self {
            sys,
            n,
            m,
            dependent,
            scratch: RefCell::new(Scratch {
                f: vec![0.0; n],
                g: vec![0.0; n * m],
                qd: vec![Dual64::from(0.0); n],
                fd: vec![Dual64::from(0.0); n],
                gd: vec![Dual64::from(0.0); n * m],
                qv: vec![Lanes::from(0.0); n],
                fv: vec![Lanes::from(0.0); n],
                gv: vec![Lanes::from(0.0); n * m],
                qw: vec![Wide::from(0.0); wide],
                fw: vec![Wide::from(0.0); wide],
                gw: vec![Wide::from(0.0); wide * m],
            }),
        }
    }

    /// The system.
    pub fn system(&self) -> &'a M {
        self.sys
    }

    /// Its state dimension n.
    pub fn nx(&self) -> usize {
        self.n
    }

    /// Its number of inputs m.
    pub fn nu(&self) -> usize {
        self.m
    }

    /// The coordinates the fields read ([`ControlAffine::depends_on`]), in
    /// order: the columns of A that can be nonzero.
    pub fn dependent(&self) -> &[usize] {
        &self.dependent
    }

    /// q' = f(q) + G(q) u into `out`; also returns G(q) (row-major) in `g_out`
    /// when given.
    pub fn velocity(&self, q: &[f64], u: &[f64], out: &mut [f64], g_out: Option<&mut [f64]>) {
        let m = self.m;
        let mut s = self.scratch.borrow_mut();
        let Scratch { f, g, .. } = &mut *s;
        self.sys.fields(q, f, g);
        for (i, o) in out.iter_mut().enumerate() {
            *o = f[i] + (0..m).map(|j| g[i * m + j] * u[j]).sum::<f64>();
        }
        if let Some(go) = g_out {
            go.copy_from_slice(g);
        }
    }

    /// A = ∂(f + G u)/∂q at (q, u), row-major n × n, by forward-mode AD.
    pub fn velocity_jacobian(&self, q: &[f64], u: &[f64], a: &mut [f64]) {
        self.velocity_and_jacobian(q, u, None, None, a);
    }

    /// q' = f + G u, G and A = ∂(f + G u)/∂q in one sweep: forward-mode
    /// passes over the coordinates the fields depend on
    /// ([`ControlAffine::depends_on`]), whose real parts also give the
    /// velocity. With three to five such coordinates the passes carry five
    /// directions each (`DualSVec64<5>`), with more ten (`DualSVec64<10>`),
    /// so that the real part of every operation is computed once per pass
    /// instead of once per derivative: the exact Chaplygin planner
    /// (10 coordinates) went from 313 to 233 M instructions with two 5-wide
    /// passes instead of ten, and its four maneuvers from zero a further
    /// 7 % with one 10-wide pass.
    pub fn velocity_and_jacobian(
        &self,
        q: &[f64],
        u: &[f64],
        v_out: Option<&mut [f64]>,
        g_out: Option<&mut [f64]>,
        a: &mut [f64],
    ) {
        let n = self.n;
        // The columns of the coordinates the fields do not read stay zero.
        a.iter_mut().for_each(|v| *v = 0.0);
        let have_values = self.passes(q, u, |i, _, k, d| a[i * n + k] = d);
        self.finish(q, u, have_values, v_out, g_out);
    }

    /// The velocity f + G u (into `v_out`, when given), G (row-major, into
    /// `g_out`) and the columns of A = ∂(f + G u)/∂q of the coordinates the
    /// fields read ([`ControlAffine::depends_on`], in order) into `a`
    /// (row-major n × their count): what an adjoint sweep needs, without
    /// the zero columns.
    pub fn dependent_jacobian(
        &self,
        q: &[f64],
        u: &[f64],
        v_out: Option<&mut [f64]>,
        g_out: &mut [f64],
        a: &mut [f64],
    ) {
        let nd = self.dependent.len();
        let have_values = self.passes(q, u, |i, kd, _, d| a[i * nd + kd] = d);
        self.finish(q, u, have_values, v_out, Some(g_out));
    }

    /// The forward-mode passes over the dependent coordinates: `put(i, kd,
    /// k, ∂vᵢ/∂q_k)` for every entry (k = dependent[kd]), f and G into the scratch;
    /// whether there was a pass (whose real parts are f and G).
    #[inline(always)]
    fn passes(&self, q: &[f64], u: &[f64], mut put: impl FnMut(usize, usize, usize, f64)) -> bool {
        let (n, m) = (self.n, self.m);
        let mut s = self.scratch.borrow_mut();
        let Scratch {
            f,
            g,
            qd,
            fd,
            gd,
            qv,
            fv,
            gv,
            qw,
            fw,
            gw,
        } = &mut *s;
        let mut have_values = false;
        if self.dependent.len() > LANES {
            have_values = self.vector_passes(q, u, (qw, fw, gw), (f, g), put);
        } else if self.dependent.len() >= VECTOR_FROM {
            have_values = self.vector_passes(q, u, (qv, fv, gv), (f, g), put);
        } else {
            for (kd, &k) in self.dependent.iter().enumerate() {
                for (i, v) in qd.iter_mut().enumerate() {
                    *v = Dual64::new(q[i], if i == k { 1.0 } else { 0.0 });
                }
                self.sys.fields(qd, fd, gd);
                for i in 0..n {
                    let mut d = fd[i].eps;
                    for j in 0..m {
                        d += gd[i * m + j].eps * u[j];
                    }
                    put(i, kd, k, d);
                }
                if !have_values {
                    f.iter_mut().zip(fd.iter()).for_each(|(x, d)| *x = d.re);
                    g.iter_mut().zip(gd.iter()).for_each(|(x, d)| *x = d.re);
                    have_values = true;
                }
            }
        }
        have_values
    }

    /// Forward-mode passes of `L` directions each over the `dependent`
    /// coordinates (see [`Evaluator::passes`]); the real parts of the first
    /// give f and G.
    #[inline(always)]
    fn vector_passes<const L: usize>(
        &self,
        q: &[f64],
        u: &[f64],
        (qv, fv, gv): (
            &mut [DualSVec64<L>],
            &mut [DualSVec64<L>],
            &mut [DualSVec64<L>],
        ),
        (f, g): (&mut [f64], &mut [f64]),
        mut put: impl FnMut(usize, usize, usize, f64),
    ) -> bool {
        let (n, m) = (self.n, self.m);
        let mut have_values = false;
        for (c, chunk) in self.dependent.chunks(L).enumerate() {
            for (v, x) in qv.iter_mut().zip(q) {
                *v = DualSVec64::<L>::from_re(*x);
            }
            for (lane, &k) in chunk.iter().enumerate() {
                let mut e = SVector::<f64, L>::zeros();
                e[lane] = 1.0;
                qv[k].eps = Derivative::some(e);
            }
            self.sys.fields(qv, fv, gv);
            for i in 0..n {
                let mut d = fv[i].eps.0.unwrap_or_else(SVector::zeros);
                for j in 0..m {
                    if let Some(e) = &gv[i * m + j].eps.0 {
                        d += e * u[j];
                    }
                }
                for (lane, &k) in chunk.iter().enumerate() {
                    put(i, c * L + lane, k, d[lane]);
                }
            }
            if !have_values {
                f.iter_mut().zip(fv.iter()).for_each(|(x, d)| *x = d.re);
                g.iter_mut().zip(gv.iter()).for_each(|(x, d)| *x = d.re);
                have_values = true;
            }
        }
        have_values
    }

    /// v = f + G u into `v_out` and G into `g_out` from the scratch (after
    /// the passes; evaluated in `f64` when there was none).
    #[inline(always)]
    fn finish(
        &self,
        q: &[f64],
        u: &[f64],
        have_values: bool,
        v_out: Option<&mut [f64]>,
        g_out: Option<&mut [f64]>,
    ) {
        if v_out.is_none() && g_out.is_none() {
            return;
        }
        let m = self.m;
        let mut s = self.scratch.borrow_mut();
        let Scratch { f, g, .. } = &mut *s;
        if !have_values {
            self.sys.fields(q, f, g);
        }
        if let Some(out) = v_out {
            for (i, o) in out.iter_mut().enumerate() {
                *o = f[i] + (0..m).map(|j| g[i * m + j] * u[j]).sum::<f64>();
            }
        }
        if let Some(go) = g_out {
            go.copy_from_slice(g);
        }
    }
}

/// Central finite-difference twin of [`Evaluator::velocity_jacobian`], for
/// tests: column k is (v(q + h eₖ) − v(q − h eₖ)) / 2h with v = f + G u,
/// perturbing the coordinates. On a flat state space (Euclidean and angle
/// blocks) that is a perturbation on the manifold; for a quaternion state use
/// [`velocity_jacobian_tangent_fd`].
pub fn velocity_jacobian_fd<M: ControlAffine + ?Sized>(
    sys: &M,
    q: &[f64],
    u: &[f64],
    h: f64,
) -> Vec<f64> {
    let n = sys.nx();
    let ev = Evaluator::new(sys);
    let mut a = vec![0.0; n * n];
    let (mut vp, mut vm) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..n {
        let mut qp = q.to_vec();
        let mut qm = q.to_vec();
        qp[k] += h;
        qm[k] -= h;
        ev.velocity(&qp, u, &mut vp, None);
        ev.velocity(&qm, u, &mut vm, None);
        for i in 0..n {
            a[i * n + k] = (vp[i] - vm[i]) / (2.0 * h);
        }
    }
    a
}

/// The exact tangent-space Jacobian A·E(q) (n × k, row-major): the
/// directional derivatives of v = f + G u along the tangent directions,
/// ∂v(q ⊕ t eₖ)/∂t at t = 0, with A = ∂v/∂q by forward-mode AD and E(q) from
/// [`ControlAffine::state_space`] (k = tangent_dim; E = I and A·E = A on a
/// flat space).
pub fn velocity_jacobian_tangent<M: ControlAffine + ?Sized>(
    sys: &M,
    q: &[f64],
    u: &[f64],
) -> Result<Vec<f64>> {
    let n = sys.nx();
    check_vector("state", q, n)?;
    check_vector("input", u, sys.nu())?;
    let space = sys.state_space();
    let e = space.tangent_basis(q)?;
    let mut a = vec![0.0; n * n];
    Evaluator::new(sys).velocity_jacobian(q, u, &mut a);
    let ae = DMatrix::from_row_slice(n, n, &a) * e;
    Ok(row_major(&ae))
}

/// Central finite-difference twin of [`velocity_jacobian_tangent`], for
/// tests: column k is (v(q ⊕ h eₖ) − v(q ⊕ (−h eₖ))) / 2h, perturbing on the
/// manifold with [`StateSpace::integrate`](super::StateSpace::integrate)
/// (n × k, row-major; for a flat space the same as [`velocity_jacobian_fd`]).
pub fn velocity_jacobian_tangent_fd<M: ControlAffine + ?Sized>(
    sys: &M,
    q: &[f64],
    u: &[f64],
    h: f64,
) -> Result<Vec<f64>> {
    let n = sys.nx();
    check_vector("state", q, n)?;
    check_vector("input", u, sys.nu())?;
    check_positive("finite-difference step", h)?;
    let space = sys.state_space();
    let k = space.tangent_dim();
    let ev = Evaluator::new(sys);
    let mut a = vec![0.0; n * k];
    let (mut vp, mut vm) = (vec![0.0; n], vec![0.0; n]);
    let mut dv = vec![0.0; k];
    for j in 0..k {
        dv[j] = h;
        let qp = space.integrate(q, &dv)?;
        dv[j] = -h;
        let qm = space.integrate(q, &dv)?;
        dv[j] = 0.0;
        ev.velocity(&qp, u, &mut vp, None);
        ev.velocity(&qm, u, &mut vm, None);
        for i in 0..n {
            a[i * k + j] = (vp[i] - vm[i]) / (2.0 * h);
        }
    }
    Ok(a)
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    let (r, c) = m.shape();
    (0..r * c).map(|x| m[(x / c, x % c)]).collect()
}

#[cfg(test)]
mod tests {
    use num_dual::Dual64;

    use super::{Evaluator, LANES, VECTOR_FROM, WIDE, velocity_jacobian_fd};
    use crate::system::{ControlAffine, Scalar};

    /// The reference of the Evaluator's passes: A = ∂(f + Gu)/∂q (n × n,
    /// row-major) by one `Dual64` pass per coordinate, zero in the columns
    /// of the coordinates the fields do not read, and v = f + Gu and G
    /// from those passes' real parts.
    fn scalar_dual_reference<M: ControlAffine>(
        sys: &M,
        q: &[f64],
        u: &[f64],
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (n, m) = (sys.nx(), sys.nu());
        let (mut fd, mut gd) = (vec![Dual64::from(0.0); n], vec![Dual64::from(0.0); n * m]);
        let mut a = vec![0.0; n * n];
        for k in 0..n {
            let qd: Vec<Dual64> = (0..n)
                .map(|i| Dual64::new(q[i], if i == k { 1.0 } else { 0.0 }))
                .collect();
            sys.fields(&qd, &mut fd, &mut gd);
            if sys.depends_on(k) {
                for i in 0..n {
                    a[i * n + k] =
                        fd[i].eps + (0..m).map(|j| gd[i * m + j].eps * u[j]).sum::<f64>();
                }
            }
        }
        let v = (0..n)
            .map(|i| fd[i].re + (0..m).map(|j| gd[i * m + j].re * u[j]).sum::<f64>())
            .collect();
        (a, v, gd.iter().map(|d| d.re).collect())
    }

    /// A equals the reference to rounding (the same arithmetic, lane by
    /// lane).
    fn assert_same_jacobian(got: &[f64], want: &[f64], n: usize, what: &str) {
        for (e, (g, w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-15 * (1.0 + w.abs()),
                "{what}A[{}][{}]: {g} vs {w}",
                e / n,
                e % n
            );
        }
    }

    /// Seven coupled states, six of them read by the fields (one pass of
    /// [`WIDE`] directions, partly filled), with the elementary functions a
    /// model uses.
    struct Coupled;

    impl ControlAffine for Coupled {
        fn nx(&self) -> usize {
            7
        }
        fn nu(&self) -> usize {
            2
        }
        fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            let one = S::from(1.0);
            f[0] = q[1].sin() * q[2] + q[3] * q[3];
            f[1] = (q[0] * q[4]).cos() / (one + q[6] * q[6]);
            f[2] = (q[2] * S::from(0.3)).exp() - q[6].sqrt();
            f[3] = q[0] * q[1] * q[2] * q[3];
            f[4] = q[4].atan2(one + q[0] * q[0]);
            f[5] = q[6].ln() * q[1];
            f[6] = S::from(0.0);
            // State 5 is never read (its column of A is zero).
            for (i, k) in [1, 2, 3, 4, 6, 0, 1].into_iter().enumerate() {
                g[2 * i] = (q[k] * S::from(0.5)).tanh();
                g[2 * i + 1] = q[k].powi(2) * q[4] + one;
            }
        }
        fn depends_on(&self, i: usize) -> bool {
            i != 5
        }
    }

    /// The Jacobian of the vector-dual passes equals the one of a `Dual64`
    /// pass per coordinate (the same arithmetic, lane by lane) and agrees
    /// with central differences.
    #[test]
    fn vector_dual_jacobian_matches_scalar_duals_and_differences() {
        const { assert!(LANES < 6 && WIDE >= 6, "the test needs a wide pass") };
        let sys = Coupled;
        let (n, m) = (7, 2);
        let q = [0.3, -0.7, 1.1, 0.4, -0.2, 0.9, 1.7];
        let u = [0.8, -1.3];
        let mut a = vec![0.0; n * n];
        let mut v = vec![0.0; n];
        let mut g = vec![0.0; n * m];
        Evaluator::new(&sys).velocity_and_jacobian(&q, &u, Some(&mut v), Some(&mut g), &mut a);
        let (want_a, want_v, want_g) = scalar_dual_reference(&sys, &q, &u);
        assert_same_jacobian(&a, &want_a, n, "");
        assert_eq!(v, want_v);
        assert_eq!(g, want_g);
        let fdiff = velocity_jacobian_fd(&sys, &q, &u, 1e-6);
        for (k, (x, y)) in a.iter().zip(&fdiff).enumerate() {
            assert!(
                (x - y).abs() < 1e-7 * (1.0 + y.abs()),
                "entry {k}: {x} vs {y}"
            );
        }
    }

    /// n states, each read by the fields (whose entries couple neighbours).
    struct Ring(usize);

    impl ControlAffine for Ring {
        fn nx(&self) -> usize {
            self.0
        }
        fn nu(&self) -> usize {
            1
        }
        fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
            let n = self.0;
            for i in 0..n {
                let (a, b) = (q[(i + 1) % n], q[(i + 3) % n]);
                f[i] = a.sin() * q[i] + b * b;
                g[i] = (a * b * S::from(0.5)).tanh() + q[i];
            }
        }
    }

    /// Every pass width — a `Dual64` pass per coordinate, [`LANES`]-wide
    /// passes, one partly filled [`WIDE`] pass, and two (the second partly
    /// filled) — gives the Jacobian of one `Dual64` pass per coordinate.
    #[test]
    fn every_pass_width_gives_the_same_jacobian() {
        const { assert!(VECTOR_FROM > 2 && LANES >= 4 && WIDE < 13) };
        for n in [2, 4, 7, 13] {
            let sys = Ring(n);
            let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.17 * i as f64).collect();
            let u = [0.7];
            let mut a = vec![0.0; n * n];
            let mut v = vec![0.0; n];
            Evaluator::new(&sys).velocity_and_jacobian(&q, &u, Some(&mut v), None, &mut a);
            let (want_a, want_v, _) = scalar_dual_reference(&sys, &q, &u);
            assert_same_jacobian(&a, &want_a, n, &format!("n = {n}, "));
            assert_eq!(v, want_v, "n = {n}");
        }
    }

    /// The dependent columns alone are the full Jacobian's columns of the
    /// coordinates the fields read, with the same G (vector-dual passes and
    /// one `Dual64` pass per coordinate).
    #[test]
    fn dependent_jacobian_is_the_full_one_on_the_read_coordinates() {
        /// Fields that read coordinates 1 and 4 only (one `Dual64` pass each).
        struct Two;
        impl ControlAffine for Two {
            fn nx(&self) -> usize {
                3 + 2
            }
            fn nu(&self) -> usize {
                1
            }
            fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
                f.iter_mut().for_each(|v| *v = q[1].sin() * q[4]);
                g.iter_mut().for_each(|v| *v = q[4].cos() + q[1]);
            }
            fn depends_on(&self, i: usize) -> bool {
                i == 1 || i == 4
            }
        }
        fn check<M: ControlAffine>(sys: &M, q: &[f64], u: &[f64]) {
            let (n, m) = (sys.nx(), sys.nu());
            let dep: Vec<usize> = (0..n).filter(|&k| sys.depends_on(k)).collect();
            let ev = Evaluator::new(sys);
            let (mut a, mut g) = (vec![0.0; n * n], vec![0.0; n * m]);
            ev.velocity_and_jacobian(q, u, None, Some(&mut g), &mut a);
            let (mut ad, mut gd) = (vec![f64::NAN; n * dep.len()], vec![f64::NAN; n * m]);
            let (mut v, mut vd) = (vec![0.0; n], vec![f64::NAN; n]);
            ev.velocity(q, u, &mut v, None);
            ev.dependent_jacobian(q, u, Some(&mut vd), &mut gd, &mut ad);
            assert_eq!(g, gd);
            for (a, b) in v.iter().zip(&vd) {
                assert!((a - b).abs() <= 1e-15 * a.abs().max(1.0), "{a} vs {b}");
            }
            for i in 0..n {
                for (kd, &k) in dep.iter().enumerate() {
                    assert_eq!(ad[i * dep.len() + kd], a[i * n + k], "A[{i}][{k}]");
                }
            }
        }
        check(
            &Coupled,
            &[0.3, -0.7, 1.1, 0.4, -0.2, 0.9, 1.7],
            &[0.8, -1.3],
        );
        check(&Two, &[0.3, -0.7, 1.1, 0.4, -0.2], &[0.8]);
    }
}
