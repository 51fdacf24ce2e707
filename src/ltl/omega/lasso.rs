//! The direct semantics of LTL on lasso words `u · v^ω`.
//!
//! A lasso word has finitely many distinct suffixes: one per position of `u` and
//! of `v`, the position after the last of `v` being the first of `v` again. The
//! value of every subformula at every position is computed bottom-up on the syntax
//! tree: the Boolean operators position by position, `X` from the next position,
//! and each of `U`, `F`, `M` as the least and each of `R`, `G`, `W` as the greatest
//! solution of its fixpoint equation over the positions (`a U b = b | (a & X (a U
//! b))`, and so on), found by iterating from all-false or all-true. Nothing here
//! uses progression, the store or the automaton.

use crate::ltl::parse::{Ast, BinOp, Spanned, UnOp};
use crate::ltl::vocab::{Label, Vocab};

/// A lasso word `prefix · cycle^ω`; `cycle` is never empty.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Lasso {
    prefix: Vec<Label>,
    cycle: Vec<Label>,
}

impl Lasso {
    /// The lasso `prefix · cycle^ω`; `None` when `cycle` is empty (an infinite word
    /// needs a part that repeats).
    pub fn new(prefix: Vec<Label>, cycle: Vec<Label>) -> Option<Lasso> {
        (!cycle.is_empty()).then_some(Lasso { prefix, cycle })
    }

    /// The labels before the cycle.
    pub fn prefix(&self) -> &[Label] {
        &self.prefix
    }

    /// The labels that repeat.
    pub fn cycle(&self) -> &[Label] {
        &self.cycle
    }

    fn len(&self) -> usize {
        self.prefix.len() + self.cycle.len()
    }

    fn label(&self, p: usize) -> Label {
        if p < self.prefix.len() {
            self.prefix[p]
        } else {
            self.cycle[p - self.prefix.len()]
        }
    }

    fn next(&self, p: usize) -> usize {
        if p + 1 < self.len() {
            p + 1
        } else {
            self.prefix.len()
        }
    }
}

/// Whether the lasso word satisfies the formula `f` (a syntax tree from
/// [`parse`](crate::ltl::parse())) over infinite traces, its propositions named
/// by `vocab`; a name that `vocab` does not know is false at every step.
pub fn lasso_satisfies(f: &Spanned, vocab: &Vocab, lasso: &Lasso) -> bool {
    eval(f, vocab, lasso)[0]
}

/// The value of `f` at every position of `lasso`.
fn eval(f: &Spanned, vocab: &Vocab, lasso: &Lasso) -> Vec<bool> {
    let n = lasso.len();
    let go = |g: &Spanned| eval(g, vocab, lasso);
    let pointwise = |a: Vec<bool>, b: Vec<bool>, op: fn(bool, bool) -> bool| -> Vec<bool> {
        a.iter().zip(&b).map(|(&x, &y)| op(x, y)).collect()
    };
    match &f.ast {
        Ast::True => vec![true; n],
        Ast::False => vec![false; n],
        Ast::Prop(name) => match vocab.lookup(name) {
            Some(p) => (0..n).map(|k| lasso.label(k).contains(p)).collect(),
            None => vec![false; n],
        },
        Ast::Unary(op, a) => {
            let a = go(a);
            let (t, f) = (vec![true; n], vec![false; n]);
            match op {
                UnOp::Not => a.iter().map(|&x| !x).collect(),
                UnOp::Next | UnOp::WeakNext => (0..n).map(|k| a[lasso.next(k)]).collect(),
                // F a = a | X F a (least), G a = a & X G a (greatest).
                UnOp::Eventually => fixpoint(lasso, &t, &a, false, false),
                UnOp::Always => fixpoint(lasso, &f, &a, true, true),
            }
        }
        Ast::Binary(op, a, b) => {
            let (a, b) = (go(a), go(b));
            match op {
                BinOp::And => pointwise(a, b, |x, y| x && y),
                BinOp::Or => pointwise(a, b, |x, y| x || y),
                BinOp::Xor => pointwise(a, b, |x, y| x != y),
                BinOp::Implies => pointwise(a, b, |x, y| !x || y),
                BinOp::Iff => pointwise(a, b, |x, y| x == y),
                // a U b = b | (a & X (a U b)), least; a W b the same, greatest.
                BinOp::Until => fixpoint(lasso, &a, &b, false, false),
                BinOp::WeakUntil => fixpoint(lasso, &a, &b, true, false),
                // a R b = b & (a | X (a R b)), greatest; a M b the same, least.
                BinOp::Release => fixpoint(lasso, &a, &b, true, true),
                BinOp::StrongRelease => fixpoint(lasso, &a, &b, false, true),
            }
        }
    }
}

/// The solution of `v = b | (a & X v)` (or, with `release`, `v = b & (a | X v)`)
/// over the positions of `lasso`: the greatest one when `greatest`, else the
/// least, by iteration from all-true or all-false until nothing changes.
fn fixpoint(lasso: &Lasso, a: &[bool], b: &[bool], greatest: bool, release: bool) -> Vec<bool> {
    let n = lasso.len();
    let mut v = vec![greatest; n];
    loop {
        let mut changed = false;
        for k in (0..n).rev() {
            let later = v[lasso.next(k)];
            let x = if release {
                b[k] && (a[k] || later)
            } else {
                b[k] || (a[k] && later)
            };
            if x != v[k] {
                v[k] = x;
                changed = true;
            }
        }
        if !changed {
            return v;
        }
    }
}
