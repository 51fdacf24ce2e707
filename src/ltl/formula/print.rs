//! Printing a formula in the text syntax.

use std::fmt;

use super::{FormulaId, Node, Store};
use crate::ltl::parse::needs_quotes;
use crate::ltl::vocab::{Prop, Vocab};

impl Store {
    /// `f` in the text syntax, with the propositions' names from `vocab`.
    pub fn display<'a>(&'a self, f: FormulaId, vocab: &'a Vocab) -> Display<'a> {
        Display {
            store: self,
            vocab,
            f,
        }
    }
}

/// A formula printed in the text syntax; see [`Store::display`].
pub struct Display<'a> {
    store: &'a Store,
    vocab: &'a Vocab,
    f: FormulaId,
}

/// Binding strength in the printer, loosest first.
#[derive(Clone, Copy, PartialEq, PartialOrd)]
enum Prec {
    Or,
    And,
    Until,
    Prefix,
}

impl Display<'_> {
    fn write(&self, out: &mut fmt::Formatter<'_>, f: FormulaId, ctx: Prec) -> fmt::Result {
        let prec = match self.store.node(f) {
            Node::Or(_) => Prec::Or,
            Node::And(_) => Prec::And,
            Node::Until(Store::TRUE, _) | Node::Release(Store::FALSE, _) => Prec::Prefix,
            Node::Until(..) | Node::Release(..) => Prec::Until,
            _ => Prec::Prefix,
        };
        let paren = prec < ctx;
        if paren {
            out.write_str("(")?;
        }
        match self.store.node(f) {
            Node::True => out.write_str("true")?,
            Node::False => out.write_str("false")?,
            Node::Prop(p) => self.write_name(out, *p)?,
            Node::NotProp(p) => {
                out.write_str("!")?;
                self.write_name(out, *p)?;
            }
            Node::And(xs) | Node::Or(xs) => {
                let sep = if prec == Prec::And { " & " } else { " | " };
                // Print propositions before temporal members, smaller first; the
                // order does not matter to identity (parsing sorts by id).
                let mut xs = xs.to_vec();
                xs.sort_by_key(|&x| (self.store.size(x), x));
                for (i, &x) in xs.iter().enumerate() {
                    if i > 0 {
                        out.write_str(sep)?;
                    }
                    // Members of a junction are parenthesised unless they bind at
                    // least as tightly as U (junctions are flattened, so an `&`
                    // never stands directly in an `&`).
                    self.write(out, x, Prec::Until)?;
                }
            }
            Node::Next(a) => {
                out.write_str("X ")?;
                self.write(out, *a, Prec::Prefix)?;
            }
            Node::Until(Store::TRUE, b) => {
                out.write_str("F ")?;
                self.write(out, *b, Prec::Prefix)?;
            }
            Node::WeakNext(a) => {
                out.write_str("WX ")?;
                self.write(out, *a, Prec::Prefix)?;
            }
            Node::Release(Store::FALSE, b) => {
                out.write_str("G ")?;
                self.write(out, *b, Prec::Prefix)?;
            }
            Node::Until(a, b) | Node::Release(a, b) => {
                // U and R are right-associative: the left operand needs parentheses
                // if it is itself an until or a release.
                let op = if matches!(self.store.node(f), Node::Until(..)) {
                    " U "
                } else {
                    " R "
                };
                self.write(out, *a, Prec::Prefix)?;
                out.write_str(op)?;
                self.write(out, *b, Prec::Until)?;
            }
        }
        if paren {
            out.write_str(")")?;
        }
        Ok(())
    }

    /// The name of `p`, double-quoted when it would not read back bare (`"Fb"`,
    /// which reads as `F b` unquoted).
    fn write_name(&self, out: &mut fmt::Formatter<'_>, p: Prop) -> fmt::Result {
        if (p.0 as usize) >= self.vocab.len() {
            return out.write_str("?");
        }
        let name = self.vocab.name(p);
        if needs_quotes(name) {
            write!(out, "\"{name}\"")
        } else {
            out.write_str(name)
        }
    }
}

impl fmt::Display for Display<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write(f, self.f, Prec::Or)
    }
}
