//! Analysis of control-affine systems: Lie brackets by nested forward-mode AD,
//! the Philip Hall basis, growth vectors, controllability rank tests (LARC),
//! and the sets E and S of seed 001, §7 for 3-state, 2-input systems.

mod controllability;
mod hall;
mod lie;

pub use controllability::{
    Analysis, AnalysisOptions, NormalForm, RankTest, SingularSets, analyze, rank_test,
    singular_sets,
};
pub use hall::hall_basis;
pub use lie::{Field, MAX_DEGREE, eval_field};
