//! Evaluation of a system's velocity and its exact state Jacobian.

use std::cell::RefCell;

use nalgebra::DMatrix;
use num_dual::Dual64;

use super::ControlAffine;
use crate::error::{Result, check_positive, check_vector};

/// Scratch buffers for evaluating q' = f(q) + G(q)u and A = ∂(f + Gu)/∂q.
///
/// The Jacobian is exact: one forward-mode (`Dual64`) pass per state
/// coordinate, no finite differences.
pub struct Evaluator<'a, M: ?Sized> {
    sys: &'a M,
    /// nx, nu and the coordinates the fields depend on, read once: this is
    /// the innermost loop of every integration.
    n: usize,
    m: usize,
    depends: Vec<bool>,
    scratch: RefCell<Scratch>,
}

struct Scratch {
    f: Vec<f64>,
    g: Vec<f64>,
    qd: Vec<Dual64>,
    fd: Vec<Dual64>,
    gd: Vec<Dual64>,
}

impl<'a, M: ControlAffine + ?Sized> Evaluator<'a, M> {
    /// New evaluator for `sys`.
    pub fn new(sys: &'a M) -> Self {
        let (n, m) = (sys.nx(), sys.nu());
        Self {
            sys,
            n,
            m,
            depends: (0..n).map(|k| sys.depends_on(k)).collect(),
            scratch: RefCell::new(Scratch {
                f: vec![0.0; n],
                g: vec![0.0; n * m],
                qd: vec![Dual64::from(0.0); n],
                fd: vec![Dual64::from(0.0); n],
                gd: vec![Dual64::from(0.0); n * m],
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

    /// q' = f + G u, G and A = ∂(f + G u)/∂q in one sweep: one forward-mode
    /// pass per coordinate the fields depend on ([`ControlAffine::depends_on`]),
    /// whose real parts also give the velocity.
    pub fn velocity_and_jacobian(
        &self,
        q: &[f64],
        u: &[f64],
        v_out: Option<&mut [f64]>,
        g_out: Option<&mut [f64]>,
        a: &mut [f64],
    ) {
        let (n, m) = (self.n, self.m);
        let mut s = self.scratch.borrow_mut();
        let Scratch { f, g, qd, fd, gd } = &mut *s;
        let mut have_values = false;
        for k in 0..n {
            if !self.depends[k] {
                for i in 0..n {
                    a[i * n + k] = 0.0;
                }
                continue;
            }
            for (i, v) in qd.iter_mut().enumerate() {
                *v = Dual64::new(q[i], if i == k { 1.0 } else { 0.0 });
            }
            self.sys.fields(qd, fd, gd);
            for i in 0..n {
                let mut d = fd[i].eps;
                for j in 0..m {
                    d += gd[i * m + j].eps * u[j];
                }
                a[i * n + k] = d;
            }
            if !have_values {
                f.iter_mut().zip(fd.iter()).for_each(|(x, d)| *x = d.re);
                g.iter_mut().zip(gd.iter()).for_each(|(x, d)| *x = d.re);
                have_values = true;
            }
        }
        if v_out.is_none() && g_out.is_none() {
            return;
        }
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
