//! Ground ADL formulas, as grounding builds them from quantified conditions: constants fold while the formula
//! is built (a static or unreachable atom is true or false, not a leaf), and [`dnf`] turns the rest into a
//! disjunction of conjunctions of literals, the form the grounded task keeps (one operator per disjunct of a
//! precondition, one conditional effect per disjunct of an effect condition). Fast Downward introduces axioms
//! where a normal form would blow up; here the normal form is capped and a formula past the cap is refused.

/// A ground atom: predicate index, then object indices (inline up to five arguments: grounding builds and hashes
/// many of them, and a heap vector each made it 2.7x slower).
pub type Key = smallvec::SmallVec<[u32; 6]>;

/// A ground formula in negation normal form.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Gf {
    True,
    False,
    Lit(Key, bool),
    And(Vec<Gf>),
    Or(Vec<Gf>),
}

impl Gf {
    /// A conjunction, folded: `False` if a part is, parts that are `True` dropped, nested `And`s flattened.
    pub fn and(parts: impl IntoIterator<Item = Gf>) -> Gf {
        Gf::fold(parts, true)
    }

    /// A disjunction, folded as [`Gf::and`] is.
    pub fn or(parts: impl IntoIterator<Item = Gf>) -> Gf {
        Gf::fold(parts, false)
    }

    /// A conjunction (`conj`) or disjunction of `parts`, with its unit dropped and its zero deciding.
    fn fold(parts: impl IntoIterator<Item = Gf>, conj: bool) -> Gf {
        let (unit, zero) = if conj { (Gf::True, Gf::False) } else { (Gf::False, Gf::True) };
        let mut out = Vec::new();
        for p in parts {
            match p {
                Gf::And(v) if conj => out.extend(v),
                Gf::Or(v) if !conj => out.extend(v),
                p if p == zero => return zero,
                p if p == unit => {}
                other => out.push(other),
            }
        }
        match out.len() {
            0 => unit,
            1 => out.pop().expect("one part"),
            _ if conj => Gf::And(out),
            _ => Gf::Or(out),
        }
    }
}

/// A conjunction of literals, sorted and without repeats.
pub type Conj = Vec<(Key, bool)>;

/// Most disjuncts a normal form may have.
pub const MAX_DISJUNCTS: usize = 512;

/// The formula as a disjunction of conjunctions (none: false; one empty conjunction: true), without
/// contradictory or subsumed conjunctions; `None` past [`MAX_DISJUNCTS`].
pub fn dnf(f: &Gf) -> Option<Vec<Conj>> {
    let out = match f {
        Gf::True => vec![vec![]],
        Gf::False => vec![],
        Gf::Lit(k, p) => vec![vec![(k.clone(), *p)]],
        Gf::Or(v) => {
            let mut all = Vec::new();
            for x in v {
                all.extend(dnf(x)?);
                if all.len() > 4 * MAX_DISJUNCTS {
                    all = simplify(all);
                    if all.len() > MAX_DISJUNCTS {
                        return None;
                    }
                }
            }
            all
        }
        Gf::And(v) => {
            let mut acc: Vec<Conj> = vec![vec![]];
            for x in v {
                let d = dnf(x)?;
                let mut next = Vec::with_capacity(acc.len() * d.len());
                for a in &acc {
                    for b in &d {
                        if let Some(m) = merge(a, b) {
                            next.push(m);
                        }
                    }
                }
                acc = simplify(next);
                if acc.len() > MAX_DISJUNCTS {
                    return None;
                }
                if acc.is_empty() {
                    break;
                }
            }
            acc
        }
    };
    let out = simplify(out);
    (out.len() <= MAX_DISJUNCTS).then_some(out)
}

/// The union of two conjunctions, or `None` if they contradict.
fn merge(a: &Conj, b: &Conj) -> Option<Conj> {
    let mut m: Conj = a.iter().chain(b).cloned().collect();
    m.sort();
    m.dedup();
    for w in m.windows(2) {
        if w[0].0 == w[1].0 {
            return None; // the same atom with both signs
        }
    }
    Some(m)
}

/// Sorts, removes repeats and conjunctions implied by a smaller one (`a` makes `a and b` redundant).
fn simplify(mut v: Vec<Conj>) -> Vec<Conj> {
    for c in &mut v {
        c.sort();
        c.dedup();
    }
    v.retain(|c| c.windows(2).all(|w| w[0].0 != w[1].0));
    v.sort_by(|a, b| a.len().cmp(&b.len()).then_with(|| a.cmp(b)));
    v.dedup();
    let mut kept: Vec<Conj> = Vec::with_capacity(v.len());
    for c in v {
        if !kept.iter().any(|k| k.iter().all(|l| c.binary_search(l).is_ok())) {
            kept.push(c);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lit(p: u32, pos: bool) -> Gf {
        Gf::Lit(smallvec::smallvec![p], pos)
    }

    #[test]
    fn folds_constants_and_distributes() {
        assert_eq!(Gf::and([Gf::True, lit(1, true)]), lit(1, true));
        assert_eq!(Gf::or([Gf::False, Gf::True]), Gf::True);
        assert_eq!(Gf::and([lit(1, true), Gf::False]), Gf::False);
        // (a or b) and (a or c) = a or (b and c)
        let f = Gf::and([Gf::or([lit(0, true), lit(1, true)]), Gf::or([lit(0, true), lit(2, true)])]);
        let d = dnf(&f).unwrap();
        let k = |p: u32| -> Key { smallvec::smallvec![p] };
        assert_eq!(d, vec![vec![(k(0), true)], vec![(k(1), true), (k(2), true)]]);
        // a and not a: false
        assert_eq!(dnf(&Gf::And(vec![lit(0, true), lit(0, false)])).unwrap(), Vec::<Conj>::new());
        assert_eq!(dnf(&Gf::True).unwrap(), vec![Vec::new()]);
    }

    #[test]
    fn a_normal_form_past_the_cap_is_refused() {
        // (a0 or b0) and ... and (a9 or b9): 1024 disjuncts.
        let f = Gf::And((0..10).map(|i| Gf::Or(vec![lit(2 * i, true), lit(2 * i + 1, true)])).collect());
        assert!(dnf(&f).is_none());
    }
}
