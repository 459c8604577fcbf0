//! Models for `nonholonomic`: the SRC free-floating space manipulator of seed
//! 001 (Tchoń, Respondek, Ratajczak 2018) in its forms (27), (29), (30), and
//! reference systems with known answers (unicycle, kinematic car, Brockett
//! integrator, chained form), with a registry by name and the planning task
//! set T01–T12.

pub mod api;
pub mod chaplygin;
pub mod declared_limits;
pub mod expr;
pub mod file_model;
pub mod obstacles;
pub mod read_limited;
pub mod reference;
pub mod registry;
pub mod scene;
pub mod src_manipulator;
pub mod src_normal_forms;
pub mod toml_error;

pub use file_model::{FileModel, FileModelError};
pub use registry::{Model, ModelError, build, models};
pub use src_manipulator::{SingularFamily, SrcForm, SrcManipulator, SrcParams};
