//! LTLf: from a syntax tree to a simplified formula in a store of LTLf formulas.
//!
//! Every operator of the syntax has its finite-trace meaning: `X` (and `X[!]`) is
//! strong next (a next step exists and satisfies the operand), `WX` weak next (true
//! at the last step), `F`, `G`, `U`, `R`, `W` and `M` as usual over the steps of the
//! trace. Negations are pushed down to the propositions with the dualities of LTLf:
//! `!X a = WX !a`, `!WX a = X !a`, `!(a U b) = !a R !b`, `!(a R b) = !a U !b`;
//! `a W b` is `b R (a | b)` and `a M b` is `b U (a & b)`.

use super::cosafe::{bool_id, connective};
use super::error::LtlError;
use super::formula::{FormulaId, Semantics, Store};
use super::parse::{Ast, BinOp, Spanned, UnOp};
use super::Names;

/// Converts a parsed formula into `store` (a store of LTLf formulas).
pub fn to_store(
    f: &Spanned,
    input: &str,
    names: &mut Names<'_>,
    store: &mut Store,
) -> Result<FormulaId, LtlError> {
    debug_assert_eq!(store.semantics(), Semantics::Ltlf);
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
