//! Second-order forward sensitivities of the end-point map (issue 12): q(T),
//! S = ∂q(T)/∂λ and the Hessians ∇²qᵢ(T) = ∂²qᵢ(T)/∂λ∂λ, exact up to the
//! integration tolerance.
//!
//! Along u = Φ(t)λ the state obeys q' = v(q, λ) = f(q) + G(q)Φ(t)λ, which is
//! linear in λ (∂²v/∂λ² = 0). Differentiating twice (forward over forward):
//!
//! ```text
//! S'ₐ   = A Sₐ + G eⱼ₍ₐ₎ φ_b₍ₐ₎,                       Sₐ(0) = 0,
//! Q'ₐ꜀  = A Qₐ꜀ + ∇²v[Sₐ, S꜀] + (∂G eⱼ₍ₐ₎/∂q) S꜀ φ_b₍ₐ₎
//!                            + (∂G eⱼ₍꜀₎/∂q) Sₐ φ_b₍꜀₎,   Qₐ꜀(0) = 0,
//! ```
//!
//! with A = ∂v/∂q, parameter a = (input j(a), basis function b(a)) and
//! Qₐ꜀ = ∂²q/∂λₐ∂λ꜀ (only a ≤ c is integrated). The field derivatives
//! ∂v/∂q, ∂G/∂q and ∇²v come from nested forward-mode duals
//! ([`HyperDual64`], ε₁ = eₖ, ε₂ = eₗ): one pass per pair k ≤ l of the
//! coordinates the fields depend on ([`ControlAffine::depends_on`]). The
//! augmented state has n(1 + p + p(p+1)/2) entries, all under the
//! integrator's error control.

use std::cell::{Cell, RefCell};

use nalgebra::DMatrix;
use num_dual::HyperDual64;

use super::{Dop853, IntegratorOptions, sampled_segments, step_error};
use crate::error::{Error, Result, check_finite};
use crate::param::Parametrization;
use crate::system::ControlAffine;

/// q(T), its Jacobian and the Hessian of each of its components.
#[derive(Debug, Clone)]
pub struct SecondOrderFlow {
    /// q(T).
    pub state: Vec<f64>,
    /// ∂q(T)/∂λ (n × p).
    pub jacobian: DMatrix<f64>,
    /// ∂²qᵢ(T)/∂λ² (p × p, symmetric), i = 1..n.
    pub hessians: Vec<DMatrix<f64>>,
    /// Right-hand-side evaluations used.
    pub evaluations: u64,
}

impl SecondOrderFlow {
    /// Σᵢ wᵢ ∇²qᵢ(T): the Hessian of wᵀK(λ).
    pub fn contract(&self, w: &[f64]) -> DMatrix<f64> {
        let p = self.jacobian.ncols();
        let mut h = DMatrix::zeros(p, p);
        for (hi, wi) in self.hessians.iter().zip(w) {
            if *wi != 0.0 {
                h += hi * *wi;
            }
        }
        h
    }
}

/// Number of entries of the augmented state of [`second_order`] for n states
/// and p parameters: n(1 + p + p(p+1)/2).
pub fn second_order_dim(n: usize, p: usize) -> usize {
    n * (1 + p + p * (p + 1) / 2)
}

/// Integrate q, S = ∂q/∂λ and ∂²q/∂λ² from `q0` over [0, T] under u = Φλ
/// (see the module docs), restarting at the basis breakpoints.
pub fn second_order<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    opts: &IntegratorOptions,
) -> Result<SecondOrderFlow> {
    let mut flows = second_order_at(sys, param, lambda, q0, &[], opts)?;
    flows.pop().ok_or_else(|| Error::Integration {
        t: 0.0,
        reason: "no end point".into(),
    })
}

/// [`second_order`] sampled at `times` (non-decreasing, within [0, T]; by
/// the integrator's dense output): one flow per time, then the one at T (last), so that
/// the curvature ∇²q(tₖ) of state constraints sampled at tₖ comes from the
/// same integration as the goal's.
pub fn second_order_at<M: ControlAffine + ?Sized>(
    sys: &M,
    param: &Parametrization,
    lambda: &[f64],
    q0: &[f64],
    times: &[f64],
    opts: &IntegratorOptions,
) -> Result<Vec<SecondOrderFlow>> {
    super::validate(sys, param, lambda, q0)?;
    let (n, p) = (sys.nx(), param.n_params());
    let t_end = param.horizon();
    super::check_times(times, t_end)?;
    let rhs = SecondOrderRhs::new(sys, param, lambda);
    let mut y = vec![0.0; second_order_dim(n, p)];
    y[..n].copy_from_slice(q0);
    let mut ig = Dop853::new(y.len());
    let mut evaluations = 0u64;
    let mut out = Vec::with_capacity(times.len() + 1);
    // Segments between the basis breakpoints; the samples inside come from
    // the dense output (no stops, the steps of the unsampled integration).
    for (t0, t1, local) in sampled_segments(param, times) {
        rhs.window.set((t0, t1));
        let before = evaluations;
        let stats = ig
            .integrate_dense(
                |t, y, dy| rhs.eval(t, y, dy),
                t0,
                t1,
                &mut y,
                opts,
                &local,
                |_, v| out.push(unpack(v, n, p, before)),
                |_, _| {},
            )
            .map_err(|e| step_error(e, opts))?;
        evaluations += stats.evaluations;
    }
    check_finite("integrated state", &y).map_err(|_| Error::Integration {
        t: param.horizon(),
        reason: "the state or its sensitivities became non-finite".into(),
    })?;
    out.push(unpack(&y, n, p, evaluations));
    Ok(out)
}

fn unpack(y: &[f64], n: usize, p: usize, evaluations: u64) -> SecondOrderFlow {
    let jacobian = DMatrix::from_row_slice(n, p, &y[n..n + n * p]);
    let packed = p * (p + 1) / 2;
    let base = n + n * p;
    let hessians = (0..n)
        .map(|i| {
            let q = &y[base + i * packed..base + (i + 1) * packed];
            let mut h = DMatrix::zeros(p, p);
            let mut idx = 0;
            for a in 0..p {
                for c in a..p {
                    h[(a, c)] = q[idx];
                    h[(c, a)] = q[idx];
                    idx += 1;
                }
            }
            h
        })
        .collect();
    SecondOrderFlow {
        state: y[..n].to_vec(),
        jacobian,
        hessians,
        evaluations,
    }
}

struct SecondOrderRhs<'a, M: ?Sized> {
    param: &'a Parametrization,
    lambda: &'a [f64],
    n: usize,
    m: usize,
    window: Cell<(f64, f64)>,
    derivatives: RefCell<FieldDerivatives<'a, M>>,
    scratch: RefCell<Scratch>,
}

struct Scratch {
    phi: Vec<f64>,
    u: Vec<f64>,
    /// (∇²vᵢ S) rows, n × p, for one i.
    ts: Vec<f64>,
    /// Σₖ ∂Gᵢⱼ/∂qₖ Sₖ, m × p, for one i.
    r: Vec<f64>,
    /// The rows of ts that are not zero.
    active: Vec<bool>,
}

/// f, G, A = ∂v/∂q, ∂G/∂q and ∇²v of v = f + G u at a point, by hyper-dual
/// passes (ε₁ = eₖ, ε₂ = eₗ), one per pair k ≤ l of the coordinates the
/// fields depend on ([`ControlAffine::depends_on`]).
pub(super) struct FieldDerivatives<'a, M: ?Sized> {
    sys: &'a M,
    n: usize,
    m: usize,
    /// Coordinates the fields depend on.
    pub dep: Vec<usize>,
    qh: Vec<HyperDual64>,
    fh: Vec<HyperDual64>,
    gh: Vec<HyperDual64>,
    pub f: Vec<f64>,
    pub g: Vec<f64>,
    /// A = ∂v/∂q, n × n row-major.
    pub a: Vec<f64>,
    /// ∂Gᵢⱼ/∂qₖ at [(i·m + j)·n + k].
    pub dg: Vec<f64>,
    /// ∂²vᵢ/∂qₖ∂qₗ at [(i·n + k)·n + l].
    pub t2: Vec<f64>,
}

impl<'a, M: ControlAffine + ?Sized> FieldDerivatives<'a, M> {
    pub(super) fn new(sys: &'a M) -> Self {
        let (n, m) = (sys.nx(), sys.nu());
        let zero = HyperDual64::from(0.0);
        Self {
            sys,
            n,
            m,
            dep: (0..n).filter(|&k| sys.depends_on(k)).collect(),
            qh: vec![zero; n],
            fh: vec![zero; n],
            gh: vec![zero; n * m],
            f: vec![0.0; n],
            g: vec![0.0; n * m],
            a: vec![0.0; n * n],
            dg: vec![0.0; n * m * n],
            t2: vec![0.0; n * n * n],
        }
    }

    /// Evaluate everything at (q, u).
    pub(super) fn eval(&mut self, q: &[f64], u: &[f64]) {
        let (n, m) = (self.n, self.m);
        let Self {
            sys,
            dep,
            qh,
            fh,
            gh,
            f,
            g,
            a,
            dg,
            t2,
            ..
        } = self;
        a.iter_mut().for_each(|v| *v = 0.0);
        dg.iter_mut().for_each(|v| *v = 0.0);
        t2.iter_mut().for_each(|v| *v = 0.0);
        if dep.is_empty() {
            sys.fields(q, f, g);
            return;
        }
        for (ik, &k) in dep.iter().enumerate() {
            for &l in &dep[ik..] {
                for (i, v) in qh.iter_mut().enumerate() {
                    *v = HyperDual64::new(
                        q[i],
                        if i == k { 1.0 } else { 0.0 },
                        if i == l { 1.0 } else { 0.0 },
                        0.0,
                    );
                }
                sys.fields(qh, fh, gh);
                for i in 0..n {
                    let mut second = fh[i].eps1eps2;
                    for j in 0..m {
                        second += gh[i * m + j].eps1eps2 * u[j];
                    }
                    t2[(i * n + k) * n + l] = second;
                    t2[(i * n + l) * n + k] = second;
                }
                if k == l {
                    for i in 0..n {
                        let mut first = fh[i].eps1;
                        for j in 0..m {
                            let d = gh[i * m + j].eps1;
                            dg[(i * m + j) * n + k] = d;
                            first += d * u[j];
                        }
                        a[i * n + k] = first;
                    }
                    if ik == 0 {
                        f.iter_mut().zip(fh.iter()).for_each(|(x, d)| *x = d.re);
                        g.iter_mut().zip(gh.iter()).for_each(|(x, d)| *x = d.re);
                    }
                }
            }
        }
    }
}

impl<'a, M: ControlAffine + ?Sized> SecondOrderRhs<'a, M> {
    fn new(sys: &'a M, param: &'a Parametrization, lambda: &'a [f64]) -> Self {
        let (n, m, p) = (sys.nx(), sys.nu(), param.n_params());
        Self {
            param,
            lambda,
            n,
            m,
            window: Cell::new((0.0, param.horizon())),
            derivatives: RefCell::new(FieldDerivatives::new(sys)),
            scratch: RefCell::new(Scratch {
                phi: vec![0.0; param.basis().len()],
                u: vec![0.0; m],
                ts: vec![0.0; n * p],
                r: vec![0.0; m * p],
                active: vec![false; n],
            }),
        }
    }

    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let mut guard = self.scratch.borrow_mut();
        let s = &mut *guard;
        let (w0, w1) = self.window.get();
        let eps = 1e-13 * self.param.horizon();
        let te = if w1 - w0 > 4.0 * eps {
            t.clamp(w0 + eps, w1 - eps)
        } else {
            t
        };
        self.param.eval(te, self.lambda, &mut s.phi, &mut s.u);
        let mut d = self.derivatives.borrow_mut();
        d.eval(&y[..n], &s.u);
        let FieldDerivatives {
            f, g, a, dg, t2, ..
        } = &*d;
        let Scratch {
            phi,
            u,
            ts,
            r,
            active,
        } = s;
        let pb = phi.len();
        let p = pb * m;
        let packed = p * (p + 1) / 2;
        let (dq, rest) = dy.split_at_mut(n);
        let (ds, dh) = rest.split_at_mut(n * p);
        let sens = &y[n..n + n * p];
        let hess = &y[n + n * p..];
        for i in 0..n {
            dq[i] = f[i] + (0..m).map(|j| g[i * m + j] * u[j]).sum::<f64>();
        }
        // S' = A S + G Φᵤ.
        for i in 0..n {
            let row = &mut ds[i * p..(i + 1) * p];
            for (block, gij) in row.chunks_exact_mut(pb).zip(&g[i * m..(i + 1) * m]) {
                for (r, fv) in block.iter_mut().zip(phi.iter()) {
                    *r = gij * fv;
                }
            }
            for k in 0..n {
                let aik = a[i * n + k];
                if aik != 0.0 {
                    for (r, xv) in row.iter_mut().zip(&sens[k * p..(k + 1) * p]) {
                        *r += aik * xv;
                    }
                }
            }
        }
        // Q'ᵢ = A Qᵢ + Sᵀ ∇²vᵢ S + cross terms.
        for i in 0..n {
            // ts = ∇²vᵢ S (n × p), r = Σₖ ∂Gᵢⱼ/∂qₖ Sₖ (m × p).
            let mut curved = false;
            ts.iter_mut().for_each(|v| *v = 0.0);
            active.iter_mut().for_each(|v| *v = false);
            for k in 0..n {
                for l in 0..n {
                    let c = t2[(i * n + k) * n + l];
                    if c != 0.0 {
                        curved = true;
                        active[k] = true;
                        let (row, src) = (&mut ts[k * p..(k + 1) * p], &sens[l * p..(l + 1) * p]);
                        row.iter_mut().zip(src).for_each(|(r, x)| *r += c * x);
                    }
                }
            }
            let mut crossed = false;
            r.iter_mut().for_each(|v| *v = 0.0);
            for j in 0..m {
                for k in 0..n {
                    let c = dg[(i * m + j) * n + k];
                    if c != 0.0 {
                        crossed = true;
                        let (row, src) = (&mut r[j * p..(j + 1) * p], &sens[k * p..(k + 1) * p]);
                        row.iter_mut().zip(src).for_each(|(r, x)| *r += c * x);
                    }
                }
            }
            let out = &mut dh[i * packed..(i + 1) * packed];
            out.iter_mut().for_each(|v| *v = 0.0);
            for k in 0..n {
                let aik = a[i * n + k];
                if aik != 0.0 {
                    let src = &hess[k * packed..(k + 1) * packed];
                    out.iter_mut().zip(src).for_each(|(o, x)| *o += aik * x);
                }
            }
            if !curved && !crossed {
                continue;
            }
            if curved {
                // Sᵀ(∇²vᵢ S), row k of S against row k of ts, over the rows
                // of ts that are not zero.
                for k in (0..n).filter(|&k| active[k]) {
                    let (srow, trow) = (&sens[k * p..(k + 1) * p], &ts[k * p..(k + 1) * p]);
                    let mut idx = 0;
                    for aa in 0..p {
                        let len = p - aa;
                        let sa = srow[aa];
                        if sa != 0.0 {
                            out[idx..idx + len]
                                .iter_mut()
                                .zip(&trow[aa..])
                                .for_each(|(o, t)| *o += sa * t);
                        }
                        idx += len;
                    }
                }
            }
            if crossed {
                let mut idx = 0;
                for aa in 0..p {
                    let (ja, fa) = (aa / pb, phi[aa % pb]);
                    let ra = &r[ja * p..(ja + 1) * p];
                    for cc in aa..p {
                        let (jc, fc) = (cc / pb, phi[cc % pb]);
                        out[idx] += fa * ra[cc] + fc * r[jc * p + aa];
                        idx += 1;
                    }
                }
            }
        }
    }
}
