//! # nonholonomic
//!
//! Analysis and motion planning of nonholonomic and underactuated robots
//! modelled as control-affine systems q' = f(q) + G(q) u.
//!
//! - [`system`]: the [`system::ControlAffine`] trait, generic over the scalar so
//!   that one model definition gives values and exact (AD) Jacobians;
//! - [`param`]: orthonormal control parametrizations (Fourier, Legendre,
//!   piecewise constant / linear);
//! - [`sim`]: error-controlled integration with sensitivities and Gramians;
//! - [`plan`]: the end-point map and the Jacobian pseudoinverse planner.
//!
//! ```
//! use nonholonomic::param::{BasisSpec, Parametrization};
//! use nonholonomic::plan::{plan, PlannerOptions, Task};
//! use nonholonomic::system::{ControlAffine, Scalar};
//!
//! /// Brockett's integrator x' = u1, y' = u2, z' = x u2 − y u1.
//! struct Brockett;
//! impl ControlAffine for Brockett {
//!     fn nx(&self) -> usize { 3 }
//!     fn nu(&self) -> usize { 2 }
//!     fn fields<S: Scalar>(&self, q: &[S], f: &mut [S], g: &mut [S]) {
//!         let (zero, one) = (S::from(0.0), S::from(1.0));
//!         f.iter_mut().for_each(|v| *v = zero);
//!         g.copy_from_slice(&[one, zero, zero, one, -q[1], q[0]]);
//!     }
//!     fn is_driftless(&self) -> bool { true }
//! }
//! let task = Task { name: "lift".into(), start: vec![0.0; 3], goal: vec![0.0, 0.0, 1.0], horizon: 1.0 };
//! let param = Parametrization::new(BasisSpec::Fourier { harmonics: 1 }.build(1.0)?, 2);
//! let report = plan(&Brockett, &task, &param, &PlannerOptions::default())?;
//! assert!(report.status.is_success());
//! assert!(report.endpoint_error <= 1e-10);
//! # Ok::<(), nonholonomic::Error>(())
//! ```

pub mod analysis;
pub mod error;
pub mod param;
pub mod plan;
mod quadrature;
pub mod sim;
pub mod system;

pub use error::{Error, Result};
