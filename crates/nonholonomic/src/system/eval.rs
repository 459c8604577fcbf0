//! Evaluation of a system's velocity and its exact state Jacobian.

use std::cell::RefCell;

use num_dual::Dual64;

use super::ControlAffine;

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

/// Central finite-difference twin of [`Evaluator::velocity_jacobian`], for tests.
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
