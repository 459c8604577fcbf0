//! The Philip Hall basis of the free Lie algebra on the generators.

use super::lie::Field;

/// Hall basis elements of degree ≤ `max_degree` on `generators` (in that
/// order), ordered by degree, with the standard rules: [u, v] with u < v, and
/// if v = [w, x] then w ≤ u (Serre, *Lie Algebras and Lie Groups*, IV.5).
/// Their number per degree is given by Witt's formula.
pub fn hall_basis(generators: &[Field], max_degree: usize) -> Vec<Field> {
    // (field, degree, indices of the left and right factors); generators have none.
    type Element = (Field, usize, Option<(usize, usize)>);
    let mut elems: Vec<Element> = generators.iter().map(|g| (g.clone(), 1, None)).collect();
    for d in 2..=max_degree {
        let count = elems.len();
        let mut new = Vec::new();
        for iu in 0..count {
            for iv in (iu + 1)..count {
                if elems[iu].1 + elems[iv].1 != d {
                    continue;
                }
                let ok = match elems[iv].2 {
                    None => true,
                    Some((w, _)) => w <= iu,
                };
                if ok {
                    new.push((
                        Field::bracket(elems[iu].0.clone(), elems[iv].0.clone()),
                        d,
                        Some((iu, iv)),
                    ));
                }
            }
        }
        elems.extend(new);
    }
    elems.into_iter().map(|e| e.0).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Witt's formula: (1/d) Σ_{e | d} μ(e) m^{d/e}.
    fn witt(m: i64, d: i64) -> i64 {
        fn mobius(n: i64) -> i64 {
            let (mut n, mut result, mut p) = (n, 1, 2);
            while p * p <= n {
                if n % p == 0 {
                    n /= p;
                    if n % p == 0 {
                        return 0;
                    }
                    result = -result;
                }
                p += 1;
            }
            if n > 1 { -result } else { result }
        }
        (1..=d)
            .filter(|e| d % e == 0)
            .map(|e| mobius(e) * m.pow((d / e) as u32))
            .sum::<i64>()
            / d
    }

    #[test]
    fn sizes_follow_witts_formula() {
        for m in 2..=3usize {
            let gens: Vec<Field> = (0..m).map(Field::Input).collect();
            let basis = hall_basis(&gens, 5);
            for d in 1..=5 {
                let count = basis.iter().filter(|f| f.degree() == d).count() as i64;
                assert_eq!(count, witt(m as i64, d as i64), "m = {m}, degree {d}");
            }
        }
    }

    #[test]
    fn two_generators_low_degrees() {
        let basis = hall_basis(&[Field::Input(0), Field::Input(1)], 3);
        let names: Vec<String> = basis.iter().map(ToString::to_string).collect();
        assert_eq!(
            names,
            ["g1", "g2", "[g1, g2]", "[g1, [g1, g2]]", "[g2, [g1, g2]]"]
        );
    }
}
