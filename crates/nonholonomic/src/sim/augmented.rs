//! The augmented right-hand sides integrated by [`super::flow`].

use std::cell::{Cell, RefCell};

use crate::param::Parametrization;
use crate::system::{ControlAffine, Evaluator};

/// What is integrated alongside the state q.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// q only.
    State,
    /// q and the sensitivity S = ∂q/∂λ: S' = A S + G Φᵤ, S(0) = 0, with
    /// A = ∂(f + Gu)/∂q and Φᵤ = ∂u/∂λ (the linear approximation (5)).
    Sensitivity,
    /// q and W(t) = ∫₀ᵗ Φ(t,s) B(s) B(s)ᵀ Φ(t,s)ᵀ ds: W' = A W + W Aᵀ + B Bᵀ,
    /// W(0) = 0, so that W(T) is the Gramian M of eq. (7), B = G(q(t)).
    Gramian,
    /// q and the fundamental matrix X(t) = Φ(t, 0): X' = A X, X(0) = I.
    Fundamental,
    /// The Hamiltonian system (15)/(16) of H = pᵀ(f + Gu): q and the adjoint
    /// p with p' = −(∂(f + Gu)/∂q)ᵀ p (p(0) set by the caller).
    Hamiltonian,
}

pub(super) struct Augmented<'a, M: ?Sized> {
    ev: Evaluator<'a, M>,
    param: &'a Parametrization,
    lambda: &'a [f64],
    mode: Mode,
    window: Cell<(f64, f64)>,
    scratch: RefCell<Scratch>,
}

struct Scratch {
    phi: Vec<f64>,
    u: Vec<f64>,
    a: Vec<f64>,
    g: Vec<f64>,
}

impl<'a, M: ControlAffine + ?Sized> Augmented<'a, M> {
    pub(super) fn new(
        sys: &'a M,
        param: &'a Parametrization,
        lambda: &'a [f64],
        mode: Mode,
    ) -> Self {
        let (n, m) = (sys.nx(), sys.nu());
        Self {
            ev: Evaluator::new(sys),
            param,
            lambda,
            mode,
            window: Cell::new((0.0, param.horizon())),
            scratch: RefCell::new(Scratch {
                phi: vec![0.0; param.basis().len()],
                u: vec![0.0; m],
                a: vec![0.0; n * n],
                g: vec![0.0; n * m],
            }),
        }
    }

    fn extra(&self) -> usize {
        let n = self.ev.system().nx();
        match self.mode {
            Mode::State => 0,
            Mode::Sensitivity => n * self.param.n_params(),
            Mode::Gramian | Mode::Fundamental => n * n,
            Mode::Hamiltonian => n,
        }
    }

    pub(super) fn initial(&self, q0: &[f64]) -> Vec<f64> {
        let n = q0.len();
        let mut y = vec![0.0; n + self.extra()];
        y[..n].copy_from_slice(q0);
        if self.mode == Mode::Fundamental {
            for i in 0..n {
                y[n + i * n + i] = 1.0;
            }
        }
        y
    }

    /// Restrict control evaluation to [t0, t1]: at a breakpoint the integrator
    /// then sees the one-sided limit of the current segment.
    pub(super) fn set_window(&self, t0: f64, t1: f64) {
        self.window.set((t0, t1));
    }
}

impl<M: ControlAffine + ?Sized> Augmented<'_, M> {
    /// The time at which the control is evaluated for t: inside the current
    /// window, so that a breakpoint sees the one-sided limit.
    fn control_time(&self, t: f64) -> f64 {
        let (w0, w1) = self.window.get();
        let eps = 1e-13 * self.param.horizon();
        if w1 - w0 > 4.0 * eps {
            t.clamp(w0 + eps, w1 - eps)
        } else {
            t
        }
    }

    /// The basis values φ(t) at the control's time for t into `phi`.
    pub(super) fn basis_at(&self, t: f64, phi: &mut [f64]) {
        self.param.basis().eval(self.control_time(t), phi);
    }

    /// The state's right-hand side q' = f + G u at (t, q) into `dq`, with
    /// what the discrete adjoint needs of it: the basis values φ(t) (the
    /// control's derivative ∂uⱼ/∂λ on block j), the columns of
    /// A = ∂(f + Gu)/∂q of the coordinates the fields read
    /// ([`Augmented::dependent`]; n × their count, row-major) and G.
    pub(super) fn rhs_linearized(
        &self,
        t: f64,
        q: &[f64],
        dq: &mut [f64],
        phi: &mut [f64],
        a: &mut [f64],
        g: &mut [f64],
    ) {
        let mut s = self.scratch.borrow_mut();
        let u = &mut s.u;
        self.param.eval(self.control_time(t), self.lambda, phi, u);
        self.ev.dependent_jacobian(q, u, Some(dq), g, a);
    }

    /// The coordinates the fields read: the columns of the A of
    /// [`Augmented::rhs_linearized`].
    pub(super) fn dependent(&self) -> &[usize] {
        self.ev.dependent()
    }

    /// φ(t) and u(t) of the last [`Augmented::rhs`] evaluation into `phi`
    /// and `u`.
    pub(super) fn last_control(&self, phi: &mut [f64], u: &mut [f64]) {
        let s = self.scratch.borrow();
        phi.copy_from_slice(&s.phi);
        u.copy_from_slice(&s.u);
    }

    /// The augmented right-hand side at time t.
    pub(super) fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let (n, m) = (self.ev.nx(), self.ev.nu());
        let mut s = self.scratch.borrow_mut();
        let Scratch { phi, u, a, g } = &mut *s;
        self.param.eval(self.control_time(t), self.lambda, phi, u);
        let q = &y[..n];
        let (dq, dx) = dy.split_at_mut(n);
        if self.mode == Mode::State {
            self.ev.velocity(q, u, dq, None);
            return;
        }
        self.ev.velocity_and_jacobian(q, u, Some(dq), Some(g), a);
        let x = &y[n..];
        match self.mode {
            Mode::State => {}
            Mode::Sensitivity => {
                // Row i of S' = G Φᵤ + A S: first the input term (block j of the
                // row is Gᵢⱼ φ), then the nonzero entries of A.
                let pb = phi.len();
                let p = pb * m;
                for (i, row) in dx.chunks_exact_mut(p).enumerate().take(n) {
                    for (block, gij) in row.chunks_exact_mut(pb).zip(&g[i * m..(i + 1) * m]) {
                        for (r, f) in block.iter_mut().zip(phi.iter()) {
                            *r = gij * f;
                        }
                    }
                    for (xk, &aik) in x.chunks_exact(p).zip(&a[i * n..(i + 1) * n]) {
                        if aik != 0.0 {
                            for (r, xv) in row.iter_mut().zip(xk) {
                                *r += aik * xv;
                            }
                        }
                    }
                }
            }
            Mode::Gramian => {
                for i in 0..n {
                    for j in 0..n {
                        let mut v = 0.0;
                        for k in 0..n {
                            v += a[i * n + k] * x[k * n + j] + x[i * n + k] * a[j * n + k];
                        }
                        for l in 0..m {
                            v += g[i * m + l] * g[j * m + l];
                        }
                        dx[i * n + j] = v;
                    }
                }
            }
            Mode::Hamiltonian => {
                for (j, dpj) in dx.iter_mut().enumerate().take(n) {
                    *dpj = -(0..n).map(|i| a[i * n + j] * x[i]).sum::<f64>();
                }
            }
            Mode::Fundamental => {
                for i in 0..n {
                    for j in 0..n {
                        dx[i * n + j] = (0..n).map(|k| a[i * n + k] * x[k * n + j]).sum();
                    }
                }
            }
        }
    }
}
