//! Analysis of control-affine systems: Lie brackets by nested forward-mode AD,
//! the Philip Hall basis, growth vectors, controllability rank tests (LARC),
//! the sets E and S of seed 001, §7 for 3-state, 2-input systems, and
//! configuration singularities (Gramian rank, singular extremals).

mod controllability;
mod equivalence;
mod hall;
mod lie;
mod singularity;

pub use controllability::{
    Analysis, AnalysisOptions, NormalForm, RankTest, SingularSets, analyze, rank_test,
    singular_sets,
};
pub use equivalence::{
    Composed, EquivalenceResidual, FeedbackTransform, equivalence_residual, jacobian, to_eq17,
    transformed_at,
};
pub use hall::hall_basis;
pub use lie::{Field, MAX_DEGREE, eval_field};
pub use singularity::{
    ExtremalCheck, SingularityOptions, SingularityReport, configuration_singularity,
};
