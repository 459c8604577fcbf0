//! Growth vectors, Lie algebra rank conditions and the singular sets E and S.

use nalgebra::DMatrix;
use serde::Serialize;

use super::hall::hall_basis;
use super::lie::{Field, MAX_DEGREE, eval_field};
use crate::error::{Error, Result, check_vector};
use crate::system::{ControlAffine, StateSpace};

/// Options of [`analyze`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct AnalysisOptions {
    /// Highest bracket degree (≥ 1, ≤ [`MAX_DEGREE`]); default 4.
    pub depth: usize,
    /// Relative rank tolerance: singular values ≤ `rank_tol`·σ_max count as
    /// zero (default 1e-10).
    pub rank_tol: f64,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        Self {
            depth: 4,
            rank_tol: 1e-10,
        }
    }
}

/// A numerical rank decision, with the spectrum behind it.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct RankTest {
    /// The rank: number of singular values above `threshold`.
    pub rank: usize,
    /// Singular values, decreasing.
    pub singular_values: Vec<f64>,
    /// The threshold rank_tol·σ_max.
    pub threshold: f64,
    /// Smallest kept singular value over the threshold (how safely the rank
    /// is at least `rank`; ∞ when rank = 0).
    pub margin_kept: f64,
    /// Largest dropped singular value over the threshold (how safely the rank
    /// is at most `rank`; 0 when nothing is dropped).
    pub margin_dropped: f64,
}

/// Rank of the span of `vectors` (each of length n): the number of singular
/// values σᵢ > rank_tol·σ_max of the n × len matrix [v₁ … v_len]. For a
/// state space with a quaternion block pass tangent vectors
/// ([`StateSpace::to_tangent`]) and n = tangent_dim.
pub fn rank_test(vectors: &[Vec<f64>], n: usize, rank_tol: f64) -> RankTest {
    if vectors.is_empty() || n == 0 {
        return RankTest {
            rank: 0,
            singular_values: vec![],
            threshold: 0.0,
            margin_kept: f64::INFINITY,
            margin_dropped: 0.0,
        };
    }
    let m = DMatrix::from_fn(n, vectors.len(), |i, j| vectors[j][i]);
    let mut s = crate::plan::singular_values(&m);
    s.sort_by(|a, b| b.total_cmp(a));
    let smax = s.first().copied().unwrap_or(0.0);
    let threshold = rank_tol * smax;
    let rank = if smax == 0.0 {
        0
    } else {
        s.iter().filter(|&&v| v > threshold).count()
    };
    let margin_kept = if rank == 0 || threshold == 0.0 {
        f64::INFINITY
    } else {
        s[rank - 1] / threshold
    };
    let margin_dropped = if rank < s.len() && threshold > 0.0 {
        s[rank] / threshold
    } else {
        0.0
    };
    RankTest {
        rank,
        singular_values: s,
        threshold,
        margin_kept,
        margin_dropped,
    }
}

/// For 3-state, 2-input systems: E = {det(f, g₁, g₂) = 0} and
/// S = {det(g₁, g₂, [g₁, g₂]) = 0} (seed 001, §7).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct SingularSets {
    /// det(f, g₁, g₂) at the point.
    pub det_e: f64,
    /// det(g₁, g₂, [g₁, g₂]) at the point.
    pub det_s: f64,
    /// Whether the point is in E (|det_e| ≤ rank_tol·|f||g₁||g₂|).
    pub in_e: bool,
    /// Whether the point is in S (|det_s| ≤ rank_tol·|g₁||g₂||[g₁, g₂]|).
    pub in_s: bool,
    /// max over h ∈ {[g₁, [g₁, g₂]], [g₂, [g₁, g₂]]} of |det(g₁, g₂, h)|: the
    /// genericity condition of the normal forms on S.
    pub det_h: f64,
}

/// The local normal forms of Theorem 1 (seed 001, eqs. (31)–(34)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub enum NormalForm {
    /// (31): ż₁ = v₁, ż₂ = v₂, ż₃ = 1 + z₁v₂ — off E ∪ S (Respondek et al. \[7\]).
    #[serde(rename = "31")]
    N31,
    /// (32): on S, off E, with g₁, g₂, h independent (Theorem 1, item 2;
    /// proved there for the SRC manipulator).
    #[serde(rename = "32")]
    N32,
    /// (33): driftless, off S — Darboux (contact).
    #[serde(rename = "33")]
    N33,
    /// (34): driftless, on S with g₁, g₂, h independent — Martinet.
    #[serde(rename = "34")]
    N34,
}

impl NormalForm {
    /// "31" … "34".
    pub fn as_str(self) -> &'static str {
        match self {
            NormalForm::N31 => "31",
            NormalForm::N32 => "32",
            NormalForm::N33 => "33",
            NormalForm::N34 => "34",
        }
    }
}

/// The result of [`analyze`].
///
/// Every rank is that of tangent vectors: the bracket values X(q) (computed
/// in coordinates by nested AD) are mapped to the tangent space of the
/// model's [`StateSpace`] by v = E(q)⁺ X(q) ([`StateSpace::to_tangent`]) and
/// compared with k = `tangent_dim` (k = n for Euclidean/angle-only models;
/// 14 for the 15-coordinate Chaplygin state S³ × ℝ¹¹).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Analysis {
    /// The point.
    pub point: Vec<f64>,
    /// The geometry the ranks were taken in.
    pub state_space: StateSpace,
    /// Dimension k of the tangent space the ranks are compared with.
    pub tangent_dim: usize,
    /// The Hall brackets of the input fields used, with their values (in
    /// coordinates, n entries).
    pub brackets: Vec<(String, Vec<f64>)>,
    /// dim of the flag Δ₁ ⊂ Δ₂ ⊂ … of the control distribution, up to the
    /// first k with rank `tangent_dim` (or the depth).
    pub growth_vector: Vec<usize>,
    /// Whether the input fields' brackets span the tangent space (LARC,
    /// driftless case).
    pub bracket_generating: bool,
    /// The rank test behind `bracket_generating`.
    pub rank: RankTest,
    /// Whether brackets of {f, g₁, …} span the tangent space
    /// (accessibility, affine case). A mechanical model with conserved
    /// quantities (the Chaplygin sphere's spatial momentum) is never
    /// accessible in its full state: then `tangent_dim − accessibility_rank`
    /// counts the directions missing, and the question to ask is another
    /// (configuration controllability from rest).
    pub accessible: bool,
    /// The rank test behind `accessible`.
    pub accessibility_rank: RankTest,
    /// E and S for 3-state, 2-input systems.
    pub singular_sets: Option<SingularSets>,
    /// The applicable normal form of Theorem 1, when one applies.
    pub normal_form: Option<NormalForm>,
}

fn det3(a: &[f64], b: &[f64], c: &[f64]) -> f64 {
    a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
        + a[2] * (b[0] * c[1] - b[1] * c[0])
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// E and S at `q` for a 3-state, 2-input system (`None` otherwise).
pub fn singular_sets<M: ControlAffine + ?Sized>(
    sys: &M,
    q: &[f64],
    rank_tol: f64,
) -> Result<Option<SingularSets>> {
    if sys.nx() != 3 || sys.nu() != 2 {
        return Ok(None);
    }
    let (g1f, g2f) = (Field::Input(0), Field::Input(1));
    let b12 = Field::bracket(g1f.clone(), g2f.clone());
    let f = eval_field(sys, &Field::Drift, q)?;
    let g1 = eval_field(sys, &g1f, q)?;
    let g2 = eval_field(sys, &g2f, q)?;
    let g12 = eval_field(sys, &b12, q)?;
    let h1 = eval_field(sys, &Field::bracket(g1f, b12.clone()), q)?;
    let h2 = eval_field(sys, &Field::bracket(g2f, b12), q)?;
    let det_e = det3(&f, &g1, &g2);
    let det_s = det3(&g1, &g2, &g12);
    let scale_e = norm(&f) * norm(&g1) * norm(&g2);
    let scale_s = norm(&g1) * norm(&g2) * norm(&g12);
    Ok(Some(SingularSets {
        det_e,
        det_s,
        in_e: det_e.abs() <= rank_tol * scale_e,
        in_s: det_s.abs() <= rank_tol * scale_s.max(norm(&g1) * norm(&g2)),
        det_h: det3(&g1, &g2, &h1).abs().max(det3(&g1, &g2, &h2).abs()),
    }))
}

/// Brackets, growth vector, rank conditions and (for 3 × 2 systems) the sets
/// E, S and the normal form of Theorem 1 at `q`.
pub fn analyze<M: ControlAffine + ?Sized>(
    sys: &M,
    q: &[f64],
    opts: &AnalysisOptions,
) -> Result<Analysis> {
    let n = sys.nx();
    check_vector("point", q, n)?;
    let space = sys.state_space();
    if space.config_dim() != n {
        return Err(Error::InvalidOption {
            what: "state space".into(),
            reason: format!(
                "the model declares {} coordinates in its state space but has {n}",
                space.config_dim()
            ),
        });
    }
    let k_dim = space.tangent_dim();
    // Tangent coordinates of a field value (identity on a flat space).
    let tangent = |v: &[f64]| -> Result<Vec<f64>> {
        if space.is_flat() {
            Ok(v.to_vec())
        } else {
            space.to_tangent(q, v)
        }
    };
    if opts.depth == 0 || opts.depth > MAX_DEGREE {
        return Err(Error::InvalidOption {
            what: "bracket depth".into(),
            reason: format!("{} must be between 1 and {MAX_DEGREE}", opts.depth),
        });
    }
    if !(opts.rank_tol > 0.0 && opts.rank_tol < 1.0) {
        return Err(Error::InvalidOption {
            what: "rank tolerance".into(),
            reason: format!("{} must be in (0, 1)", opts.rank_tol),
        });
    }
    let inputs: Vec<Field> = (0..sys.nu()).map(Field::Input).collect();
    let basis = hall_basis(&inputs, opts.depth);
    let mut brackets = Vec::new();
    let mut values: Vec<Vec<f64>> = Vec::new();
    let mut growth_vector = Vec::new();
    let mut rank = rank_test(&[], k_dim, opts.rank_tol);
    for k in 1..=opts.depth {
        for b in basis.iter().filter(|b| b.degree() == k) {
            let v = eval_field(sys, b, q)?;
            values.push(tangent(&v)?);
            brackets.push((b.to_string(), v));
        }
        rank = rank_test(&values, k_dim, opts.rank_tol);
        growth_vector.push(rank.rank);
        if rank.rank == k_dim {
            break;
        }
    }
    let bracket_generating = rank.rank == k_dim;
    // Accessibility: brackets of {f, g₁, …, g_m}.
    let (accessible, accessibility_rank) = if sys.is_driftless() {
        (bracket_generating, rank.clone())
    } else {
        let gens: Vec<Field> = std::iter::once(Field::Drift).chain(inputs).collect();
        let all: Vec<Vec<f64>> = hall_basis(&gens, opts.depth)
            .iter()
            .map(|b| eval_field(sys, b, q).and_then(|v| tangent(&v)))
            .collect::<Result<_>>()?;
        let r = rank_test(&all, k_dim, opts.rank_tol);
        (r.rank == k_dim, r)
    };
    let singular_sets = singular_sets(sys, q, opts.rank_tol)?;
    let normal_form = singular_sets.as_ref().and_then(|s| {
        let h_generic = s.det_h > opts.rank_tol;
        if sys.is_driftless() {
            match (s.in_s, h_generic) {
                (false, _) => Some(NormalForm::N33),
                (true, true) => Some(NormalForm::N34),
                _ => None,
            }
        } else if s.in_e {
            None
        } else {
            match (s.in_s, h_generic) {
                (false, _) => Some(NormalForm::N31),
                (true, true) => Some(NormalForm::N32),
                _ => None,
            }
        }
    });
    Ok(Analysis {
        point: q.to_vec(),
        state_space: space,
        tangent_dim: k_dim,
        brackets,
        growth_vector,
        bracket_generating,
        rank,
        accessible,
        accessibility_rank,
        singular_sets,
        normal_form,
    })
}
