//! The co-safe check: from a syntax tree to a simplified formula in the store.
//!
//! Negations are pushed inward through the propositional connectives; what remains
//! must use only `X`, `U`, `F` (and `M`, as `a M b = b U (a & b)`) with negation on
//! propositions. `G`, `R`, `W`, `WX` and negated temporal subformulas are rejected
//! with the subformula and its span; the LTLf reading of all of them is in
//! [`super::ltlf`].

use super::error::{ErrorKind, LtlError};
use super::formula::{FormulaId, Store};
use super::parse::{Ast, BinOp, Spanned, UnOp};
use super::vocab::{Vocab, VocabError};

/// How the names in a formula are resolved.
pub enum Names<'a> {
    /// Only the propositions of this vocabulary; any other name is an error.
    Known(&'a Vocab),
    /// Unknown names are added to this vocabulary (without aliases).
    Infer(&'a mut Vocab),
}

impl Names<'_> {
    pub(crate) fn resolve(
        &mut self,
        name: &str,
        input: &str,
        span: std::ops::Range<usize>,
    ) -> Result<super::Prop, LtlError> {
        let err = |kind| LtlError::new(kind, input, span.clone());
        match self {
            Names::Known(v) => v.get(name).map_err(|e| match e {
                VocabError::Unknown { name, known } => err(ErrorKind::UnknownProp { name, known }),
                _ => unreachable!("lookup only fails as unknown"),
            }),
            Names::Infer(v) => match v.lookup(name) {
                Some(p) => Ok(p),
                None => v.add(name, None).map_err(|_| err(ErrorKind::TooManyProps)),
            },
        }
    }
}

/// Converts a parsed formula into the store, checking that it is co-safe.
pub fn to_store(
    f: &Spanned,
    input: &str,
    names: &mut Names<'_>,
    store: &mut Store,
) -> Result<FormulaId, LtlError> {
    convert(f, false, input, names, store)
}

fn not_cosafe(f: &Spanned, input: &str, reason: &'static str) -> LtlError {
    LtlError::new(
        ErrorKind::NotCoSafe {
            subformula: input[f.span.clone()].to_string(),
            reason,
        },
        input,
        f.span.clone(),
    )
}

/// `negated` says whether an odd number of negations stands above `f`.
fn convert(
    f: &Spanned,
    negated: bool,
    input: &str,
    names: &mut Names<'_>,
    store: &mut Store,
) -> Result<FormulaId, LtlError> {
    let go = |g: &Spanned, neg: bool, names: &mut Names<'_>, store: &mut Store| {
        convert(g, neg, input, names, store)
    };
    let negated_temporal = "is a negated temporal formula (only propositions may be negated)";
    Ok(match &f.ast {
        Ast::True => bool_id(!negated),
        Ast::False => bool_id(negated),
        Ast::Prop(name) => {
            let p = names.resolve(name, input, f.span.clone())?;
            if negated {
                store.not_prop(p)
            } else {
                store.prop(p)
            }
        }
        Ast::Unary(UnOp::Not, a) => go(a, !negated, names, store)?,
        Ast::Unary(op, a) => {
            if negated {
                return Err(not_cosafe(f, input, negated_temporal));
            }
            match op {
                UnOp::Next => {
                    let a = go(a, false, names, store)?;
                    store.next(a)
                }
                UnOp::Eventually => {
                    let a = go(a, false, names, store)?;
                    store.eventually(a)
                }
                UnOp::Always => {
                    return Err(not_cosafe(
                        f,
                        input,
                        "uses G (always), which no finite prefix settles \
                         (write the task with F and U, or use --semantics ltlf)",
                    ))
                }
                UnOp::WeakNext => {
                    return Err(not_cosafe(
                        f,
                        input,
                        "uses WX (weak next), which only has a meaning on finite traces \
                         (use X, or use --semantics ltlf)",
                    ))
                }
                UnOp::Not => unreachable!("handled above"),
            }
        }
        Ast::Binary(op, a, b) => match op {
            BinOp::And | BinOp::Or | BinOp::Implies | BinOp::Iff | BinOp::Xor => {
                connective(*op, a, b, negated, names, store, &go)?
            }
            BinOp::Until | BinOp::StrongRelease => {
                if negated {
                    return Err(not_cosafe(f, input, negated_temporal));
                }
                let x = go(a, false, names, store)?;
                let y = go(b, false, names, store)?;
                if *op == BinOp::Until {
                    store.until(x, y)
                } else {
                    // a M b = b U (a & b)
                    let both = store.and2(x, y);
                    store.until(y, both)
                }
            }
            BinOp::Release => {
                return Err(not_cosafe(
                    f,
                    input,
                    "uses R (release), which is not co-safe \
                     (write the task with F and U, or use --semantics ltlf)",
                ))
            }
            BinOp::WeakUntil => {
                return Err(not_cosafe(
                    f,
                    input,
                    "uses W (weak until), which is not co-safe \
                     (write the task with F and U, or use --semantics ltlf)",
                ))
            }
        },
    })
}

/// A conversion of an operand: formula, negated, names, store.
pub(super) type Convert<'a> =
    dyn Fn(&Spanned, bool, &mut Names<'_>, &mut Store) -> Result<FormulaId, LtlError> + 'a;

/// The propositional connective `op` of `a` and `b` (negated if `negated`), in
/// negation normal form, its operands converted by `go`: the same under both
/// semantics, which differ only in their temporal operators.
pub(super) fn connective(
    op: BinOp,
    a: &Spanned,
    b: &Spanned,
    negated: bool,
    names: &mut Names<'_>,
    store: &mut Store,
    go: &Convert<'_>,
) -> Result<FormulaId, LtlError> {
    Ok(match op {
        BinOp::And | BinOp::Or => {
            let x = go(a, negated, names, store)?;
            let y = go(b, negated, names, store)?;
            // De Morgan: under negation & becomes |.
            if (op == BinOp::And) != negated {
                store.and2(x, y)
            } else {
                store.or2(x, y)
            }
        }
        BinOp::Implies => {
            // a -> b  =  !a | b;   !(a -> b)  =  a & !b
            let x = go(a, !negated, names, store)?;
            let y = go(b, negated, names, store)?;
            if negated {
                store.and2(x, y)
            } else {
                store.or2(x, y)
            }
        }
        BinOp::Iff | BinOp::Xor => {
            // a <-> b = (a & b) | (!a & !b);  a xor b = !(a <-> b).
            let neg = negated != (op == BinOp::Xor);
            let pa = go(a, false, names, store)?;
            let na = go(a, true, names, store)?;
            let (pb, nb) = (go(b, false, names, store)?, go(b, true, names, store)?);
            let (l, r) = if neg {
                (store.and2(pa, nb), store.and2(na, pb))
            } else {
                (store.and2(pa, pb), store.and2(na, nb))
            };
            store.or2(l, r)
        }
        _ => unreachable!("{op:?} is a temporal operator, not a connective"),
    })
}

/// The constant `b`.
pub(super) fn bool_id(b: bool) -> FormulaId {
    if b {
        Store::TRUE
    } else {
        Store::FALSE
    }
}

#[cfg(test)]
mod tests {
    use super::super::parse::parse;
    use super::*;

    fn check(input: &str) -> Result<String, LtlError> {
        let mut vocab = Vocab::new();
        let mut store = Store::new();
        let ast = parse(input)?;
        let f = to_store(&ast, input, &mut Names::Infer(&mut vocab), &mut store)?;
        Ok(store.display(f, &vocab).to_string())
    }

    #[test]
    fn cosafe_formulas_are_accepted_in_nnf() {
        assert_eq!(check("!(a | !b)").unwrap(), "!a & b");
        assert_eq!(check("a -> F b").unwrap(), "!a | F b");
        assert_eq!(check("a M b").unwrap(), "b U (a & b)");
        assert_eq!(check("!(a -> b)").unwrap(), "a & !b");
        assert_eq!(check("a xor b").unwrap(), "(a & !b) | (!a & b)");
        assert_eq!(check("F (a & F b)").unwrap(), "F (a & F b)");
        assert_eq!(check("(a <-> b) U c").unwrap(), "((a & b) | (!a & !b)) U c");
    }

    #[test]
    fn non_cosafe_formulas_name_the_subformula_and_point_at_it() {
        let cases: &[(&str, &str, std::ops::Range<usize>)] = &[
            ("F a & G b", "G b", 6..9),
            ("!F a", "F a", 1..4),
            ("a R b", "a R b", 0..5),
            ("F (a W b)", "(a W b)", 2..9),
            ("(F a) -> b", "(F a)", 0..5),
            ("F a <-> b", "F a", 0..3),
            ("!(a U b)", "(a U b)", 1..8),
            ("!X a", "X a", 1..4),
            ("F (a & WX b)", "WX b", 7..11),
        ];
        for (input, sub, span) in cases {
            let e = check(input).unwrap_err();
            assert_eq!(&e.span, span, "{input}");
            match &e.kind {
                ErrorKind::NotCoSafe { subformula, .. } => assert_eq!(subformula, sub, "{input}"),
                k => panic!("{input}: {k:?}"),
            }
            assert!(e.to_string().contains("not co-safe"), "{e}");
            // G, R, W and WX are LTLf's: the message says how to use them.
            let hint = ["G b", "a R b", "(a W b)", "WX b"].contains(sub);
            assert_eq!(
                e.to_string().contains("or use --semantics ltlf"),
                hint,
                "{e}"
            );
        }
    }

    #[test]
    fn unknown_propositions_are_an_error_with_a_known_vocabulary() {
        let vocab = Vocab::from_pairs([("got_wood", Some('a'))]).unwrap();
        let mut store = Store::new();
        let input = "F (a & F zz)";
        let ast = parse(input).unwrap();
        let e = to_store(&ast, input, &mut Names::Known(&vocab), &mut store).unwrap_err();
        assert_eq!(e.span, 9..11);
        assert!(e.to_string().contains("unknown proposition `zz`"), "{e}");
    }
}
