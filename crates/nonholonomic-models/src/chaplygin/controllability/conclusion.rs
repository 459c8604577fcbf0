//! The verdict of [`analyze`](super::analyze): which result of Sec. 5 (or of
//! Appendix 8) decides the case, and why, from the numbers of the report.

use super::{ControllabilityReport, SliderCheck, Verdict};
use crate::chaplygin::ChaplyginRobot;

/// The verdict, its source (theorem or lemma) and the reason.
pub(super) type Conclusion = (Verdict, String, String);

/// The verdict of the report `r` of `robot` (module docs of the parent).
pub(super) fn conclude(robot: &ChaplyginRobot, r: &ControllabilityReport) -> Conclusion {
    if let Some(c) = r.single_input.as_ref().filter(|c| !c.holds) {
        return (
            Verdict::NotControllable,
            "Lemma A.1 (Appendix 8.1); Sec. 5.3, Case 1".into(),
            format!(
                "the necessary condition fails: <Y:Y> is {:.3e} (relative {:.3e}) away from the Krylov span \
                 (rank {} of {}){}",
                c.span.residual,
                c.span.relative,
                c.krylov.rank,
                c.dimension,
                c.seed_scalar
                    .map(|s| format!("; (ν·Γe)(A·Γe) − ν·A = {s:.3e}"))
                    .unwrap_or_default()
            ),
        );
    }
    if let Some(c) = &r.sliders {
        return conclude_sliders(r, c);
    }
    if !robot.has_rotors() {
        return conclude_single_slider(r);
    }
    if !r.fibre_accessibility.accessible {
        let f = &r.fibre_accessibility;
        return (
            Verdict::Inconclusive,
            "local fibre configuration accessibility (Lie brackets of Y^A_i)".into(),
            format!(
                "the brackets up to degree {} give fibre rank {} < 5",
                f.degree, f.rank.rank
            ),
        );
    }
    if let Some(b) = r.bad_products.iter().find(|b| !b.in_span) {
        return (
            Verdict::Inconclusive,
            "good/bad symmetric product condition (Bullo–Lewis), degree 2".into(),
            format!(
                "{} fails: residual {:.3e} (relative {:.3e})",
                b.name, b.residual, b.relative
            ),
        );
    }
    conclude_rotors(robot, r)
}

fn conclude_sliders(r: &ControllabilityReport, c: &SliderCheck) -> Conclusion {
    let source = "Sec. 5.3, Case 2 (sufficient condition)".to_string();
    if c.holds && r.fibre_accessibility.accessible {
        return (
            Verdict::Controllable,
            source,
            "every (νi·Γe)Ai = (νi·Ai)Γe, the products span R³ and the fibre is accessible".into(),
        );
    }
    let worst = c.identity_residuals.iter().copied().fold(0.0, f64::max);
    (
        Verdict::Inconclusive,
        source,
        format!(
            "the sufficient condition fails: max |(νi·Γe)Ai − (νi·Ai)Γe| = {worst:.3e} (Ai not collinear with \
             Γe: sines {:?}), union rank {} of 3, fibre rank {} of 5",
            c.collinearity, c.union_span.rank, r.fibre_accessibility.rank.rank
        ),
    )
}

fn conclude_single_slider(r: &ControllabilityReport) -> Conclusion {
    let b = &r.bad_products[0];
    (
        Verdict::Inconclusive,
        "Lemma A.1 (Appendix 8.1); Sec. 5.3, Case 1".into(),
        format!(
            "the necessary condition holds; no sufficient condition of Sec. 5 covers one slider ({}: \
             residual {:.3e}, fibre rank {} of 5)",
            b.name, b.residual, r.fibre_accessibility.rank.rank
        ),
    )
}

fn conclude_rotors(robot: &ChaplyginRobot, r: &ControllabilityReport) -> Conclusion {
    let n = robot.actuators();
    let sphere = robot.is_sphere();
    let fibre_rank = r.fibre_accessibility.rank.rank;
    if let Some(t) = r.two_actuators.as_ref().filter(|_| !sphere) {
        return if t.independent {
            (
                Verdict::Controllable,
                "Lemma 5.2 and Prop. 5.3(1)".into(),
                format!(
                    "fibre rank {fibre_rank}, bad products in span{{Y}}, Γe·(A1×A2) = {:.4e} = JΓe·(M12(1)×M12(2))/det M11 ≠ 0",
                    t.gamma_dot_a1_a2
                ),
            )
        } else {
            (
                Verdict::Inconclusive,
                "Lemma 5.2".into(),
                format!(
                    "{{A1, A2, Γe}} dependent: Γe·(A1×A2) = {:.3e}",
                    t.gamma_dot_a1_a2
                ),
            )
        };
    }
    let s = &r.connection.singular_values;
    let (source, what) = match (sphere, n) {
        (true, 2) => (
            "Sec. 5.2.1 and Appendix 8.2",
            format!(
                "fibre determinant {:.4e} ≠ 0",
                r.fibre_determinant.as_ref().map_or(f64::NAN, |d| d.numeric)
            ),
        ),
        (false, n) if n >= 3 => (
            "Prop. 5.3(2)",
            format!(
                "three independent rotors: σ3(A(Γe)) = {:.4e}",
                s.get(2).copied().unwrap_or(0.0)
            ),
        ),
        (true, n) if n >= 3 => (
            "Sec. 5.1 (three rotors: A(Γ) nonsingular)",
            format!(
                "σ3(A(Γe)) = {:.4e}, min over sampled Γ {:.4e}",
                s.get(2).copied().unwrap_or(0.0),
                r.connection.sampled_min_singular_value.unwrap_or(f64::NAN)
            ),
        ),
        _ => {
            return (
                Verdict::Inconclusive,
                "good/bad symmetric product condition (Bullo–Lewis), degree 2".into(),
                format!(
                    "fibre rank {fibre_rank} and the degree-2 test pass, but no result of Sec. 5 covers \
                     the higher degrees for this case"
                ),
            );
        }
    };
    (
        Verdict::Controllable,
        source.into(),
        format!("fibre rank {fibre_rank} of 5, bad products <Yi:Yi> in span{{Y}}; {what}"),
    )
}
