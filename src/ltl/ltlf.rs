//! LTLf: from a syntax tree to a simplified formula in a store of LTLf formulas.
//!
//! Every operator of the syntax has its finite-trace meaning: `X` (and `X[!]`) is
//! strong next (a next step exists and satisfies the operand), `WX` weak next (true
//! at the last step), `F`, `G`, `U`, `R`, `W` and `M` as usual over the steps of the
//! trace. Negations are pushed down to the propositions with the dualities of LTLf:
//! `!X a = WX !a`, `!WX a = X !a`, `!(a U b) = !a R !b`, `!(a R b) = !a U !b`;
//! `a W b` is `b R (a | b)` and `a M b` is `b U (a & b)`.
//!
//! The same conversion reads full LTL over infinite traces (a store of
//! [`Semantics::Ltl`]): there every step has a next one, so the store builds `WX a`
//! as `X a` and `!X a` is `X !a`.

use super::cosafe::{bool_id, connective};
use super::error::LtlError;
use super::formula::{FormulaId, Semantics, Store};
use super::parse::{Ast, BinOp, Spanned, UnOp};
use super::Names;

/// Converts a parsed formula into `store` (a store of LTLf or of LTL formulas).
pub fn to_store(
    f: &Spanned,
    input: &str,
    names: &mut Names<'_>,
    store: &mut Store,
) -> Result<FormulaId, LtlError> {
    debug_assert_ne!(store.semantics(), Semantics::Cosafe);
    convert(f, false, input, names, store)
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
            let x = go(a, negated, names, store)?;
            match (op, negated) {
                (UnOp::Next, false) | (UnOp::WeakNext, true) => store.next(x),
                (UnOp::Next, true) | (UnOp::WeakNext, false) => store.weak_next(x),
                (UnOp::Eventually, false) | (UnOp::Always, true) => store.eventually(x),
                (UnOp::Eventually, true) | (UnOp::Always, false) => store.always(x),
                (UnOp::Not, _) => unreachable!("handled above"),
            }
        }
        Ast::Binary(op, a, b) => match op {
            BinOp::And | BinOp::Or | BinOp::Implies | BinOp::Iff | BinOp::Xor => {
                connective(*op, a, b, negated, names, store, &go)?
            }
            BinOp::Until | BinOp::Release | BinOp::WeakUntil | BinOp::StrongRelease => {
                // Under negation each operator turns into its dual on the negated
                // operands: U/R, and W (= b R (a | b)) / M (= b U (a & b)).
                let x = go(a, negated, names, store)?;
                let y = go(b, negated, names, store)?;
                let op = match (op, negated) {
                    (op, false) => *op,
                    (BinOp::Until, true) => BinOp::Release,
                    (BinOp::Release, true) => BinOp::Until,
                    (BinOp::WeakUntil, true) => BinOp::StrongRelease,
                    (_, true) => BinOp::WeakUntil,
                };
                match op {
                    BinOp::Until => store.until(x, y),
                    BinOp::Release => store.release(x, y),
                    BinOp::WeakUntil => {
                        let either = store.or2(x, y);
                        store.release(y, either)
                    }
                    _ => {
                        let both = store.and2(x, y);
                        store.until(y, both)
                    }
                }
            }
        },
    })
}

#[cfg(test)]
mod tests {
    use super::super::{parse_formula, ErrorKind, Label, Vocab};
    use super::*;

    fn ltlf(input: &str) -> Result<String, LtlError> {
        let mut vocab = Vocab::new();
        let mut store = Store::with_semantics(Semantics::Ltlf);
        let f = parse_formula(input, &mut Names::Infer(&mut vocab), &mut store)?;
        Ok(store.display(f, &vocab).to_string())
    }

    #[test]
    fn every_operator_is_read_in_nnf() {
        assert_eq!(ltlf("G a").unwrap(), "G a");
        assert_eq!(ltlf("!F a").unwrap(), "G !a");
        assert_eq!(ltlf("!G a").unwrap(), "F !a");
        assert_eq!(ltlf("a R b").unwrap(), "a R b");
        assert_eq!(ltlf("!(a U b)").unwrap(), "!a R !b");
        assert_eq!(ltlf("!(a R b)").unwrap(), "!a U !b");
        assert_eq!(ltlf("a W b").unwrap(), "b R (a | b)");
        assert_eq!(ltlf("a M b").unwrap(), "b U (a & b)");
        assert_eq!(ltlf("!(a W b)").unwrap(), "!b U (!a & !b)");
        assert_eq!(ltlf("!(a M b)").unwrap(), "!b R (!a | !b)");
        assert_eq!(ltlf("X a").unwrap(), "X a");
        assert_eq!(ltlf("X[!] a").unwrap(), "X a");
        assert_eq!(ltlf("!X a").unwrap(), "WX !a");
        assert_eq!(ltlf("!WX a").unwrap(), "X !a");
        // Under LTLf `X true` asks for one more step; `WX false` for none.
        assert_eq!(ltlf("X true").unwrap(), "X true");
        assert_eq!(ltlf("WX false").unwrap(), "WX false");
        assert_eq!(ltlf("WX true").unwrap(), "true");
        assert_eq!(ltlf("G G a").unwrap(), "G a");
    }

    #[test]
    fn unsatisfiable_formulas_are_refused_with_the_reason() {
        for input in [
            "G a & F !a",
            "X false",
            "a & !a",
            "G X true",
            "F (a & WX false & X b)",
        ] {
            let e = ltlf(input).unwrap_err();
            assert_eq!(e.kind, ErrorKind::Unsatisfiable, "{input}");
            assert_eq!(e.span, 0..input.len());
            assert!(e.to_string().contains("no finite trace satisfies"), "{e}");
        }
        // Satisfiable ones, including those that need the trace to end.
        for input in [
            "G a",
            "F (a & WX false)",
            "X true",
            "a U (b & X !b)",
            "WX false",
        ] {
            assert!(ltlf(input).is_ok(), "{input}");
        }
    }

    #[test]
    fn end_of_trace_rules() {
        let mut vocab = Vocab::new();
        let mut store = Store::with_semantics(Semantics::Ltlf);
        let mut f =
            |text: &str| parse_formula(text, &mut Names::Infer(&mut vocab), &mut store).unwrap();
        let (x, wx, g, fa, u) = (f("X a"), f("WX a"), f("G a"), f("F a"), f("b U a"));
        let a = Label(1);
        assert!(!store.accepts_last(x, a));
        assert!(store.accepts_last(wx, Label::EMPTY));
        assert!(store.accepts_last(g, a));
        assert!(!store.accepts_last(g, Label::EMPTY));
        assert!(store.accepts_last(fa, a));
        assert!(!store.accepts_last(fa, Label::EMPTY));
        assert!(store.accepts_last(u, a));
        assert!(!store.accepts_last(u, Label(2)));
    }
}
