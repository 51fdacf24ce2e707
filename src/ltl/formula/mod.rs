//! The interning store of formulas in negation normal form.
//!
//! Formulas are built only through the smart constructors of [`Store`], which keep
//! them simplified (constants folded, `&`/`|` flattened, sorted and deduplicated,
//! absorption, `X true = true` under co-safe semantics, ...), so that two formulas
//! that simplify to the same form are one [`FormulaId`] and compare in O(1).
//!
//! A store has a [`Semantics`]: co-safe LTL over infinite traces (the paper's), or
//! LTLf over finite traces. Progression is the same under both; the store's
//! simplifications are sound under its own semantics (under LTLf `X true` is not
//! `true`: it asks for one more step), and [`Store::accepts_last`] gives a formula's
//! value on a trace that ends at the step being read.

use std::collections::HashMap;
use std::fmt;

use super::vocab::{Label, Prop};

mod print;
mod progress;

pub use print::Display;

/// The identity of a formula in its [`Store`].
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct FormulaId(pub(crate) u32);

impl FormulaId {
    /// The index of this formula in its store.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Which traces a formula is read over.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Hash,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Semantics {
    /// Co-safe LTL over infinite traces (the paper's): a task is satisfied when the
    /// trace so far makes every continuation satisfy it; `G`, `R`, `W` and `WX`
    /// are refused.
    #[default]
    Cosafe,
    /// LTL over finite traces: a task is satisfied when the trace so far, taken as
    /// a whole finite trace, satisfies it. `X` is strong next, `WX` weak next.
    Ltlf,
    /// Full LTL over infinite traces: every operator (`G F a`, `F G a`,
    /// `G (a -> F b)`), `WX` being `X`. No finite trace settles such a task in
    /// general: it is decided on lasso words and built into a limit-deterministic
    /// Büchi automaton ([`crate::ltl::Ldba`]), whose states are the sub-tasks LPOPL
    /// learns ([`crate::ltl::TaskLdba`]).
    Ltl,
}

impl Semantics {
    /// The name used in configurations and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Semantics::Cosafe => "cosafe",
            Semantics::Ltlf => "ltlf",
            Semantics::Ltl => "ltl",
        }
    }
}

impl fmt::Display for Semantics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Semantics {
    type Err = String;
    fn from_str(s: &str) -> Result<Semantics, String> {
        match s {
            "cosafe" => Ok(Semantics::Cosafe),
            "ltlf" => Ok(Semantics::Ltlf),
            "ltl" => Ok(Semantics::Ltl),
            other => Err(format!(
                "unknown semantics `{other}` (expected `cosafe`, `ltlf` or `ltl`)"
            )),
        }
    }
}

/// One node of a formula in negation normal form.
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// `true`.
    True,
    /// `false`.
    False,
    /// A proposition.
    Prop(Prop),
    /// A negated proposition.
    NotProp(Prop),
    /// A conjunction of two or more formulas, sorted by id.
    And(Box<[FormulaId]>),
    /// A disjunction of two or more formulas, sorted by id.
    Or(Box<[FormulaId]>),
    /// `X φ` (strong next: under LTLf a next step exists and satisfies φ).
    Next(FormulaId),
    /// `φ U ψ`; `F ψ` is `true U ψ`.
    Until(FormulaId, FormulaId),
    /// `WX φ`, weak next: true at the last step of a finite trace (LTLf only).
    WeakNext(FormulaId),
    /// `φ R ψ`; `G ψ` is `false R ψ` (LTLf and LTL).
    Release(FormulaId, FormulaId),
}

/// What a trace does to a task ([`Store::check_trace`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TraceStatus {
    /// Satisfied at this step (the number of labels read).
    Satisfied(usize),
    /// Falsified at this step.
    Falsified(usize),
    /// Neither, after the whole trace: the task still to do.
    Pending(FormulaId),
}

impl TraceStatus {
    /// `satisfied`, `falsified` or `pending`.
    pub fn name(self) -> &'static str {
        match self {
            TraceStatus::Satisfied(_) => "satisfied",
            TraceStatus::Falsified(_) => "falsified",
            TraceStatus::Pending(_) => "pending",
        }
    }

    /// The step that settled the task, if one did.
    pub fn step(self) -> Option<usize> {
        match self {
            TraceStatus::Satisfied(k) | TraceStatus::Falsified(k) => Some(k),
            TraceStatus::Pending(_) => None,
        }
    }
}

/// An interning store of formulas with memoised progression.
#[derive(Clone, Debug)]
pub struct Store {
    nodes: Vec<Node>,
    props: Vec<Label>,
    sizes: Vec<u32>,
    index: HashMap<Node, FormulaId>,
    memo: HashMap<(FormulaId, Label), FormulaId>,
    implies_memo: HashMap<(FormulaId, FormulaId, u32), bool>,
    semantics: Semantics,
    sat_memo: HashMap<FormulaId, bool>,
}

impl Default for Store {
    fn default() -> Self {
        Store::new()
    }
}

impl Store {
    /// The formula `true`.
    pub const TRUE: FormulaId = FormulaId(0);
    /// The formula `false`.
    pub const FALSE: FormulaId = FormulaId(1);

    /// A store of co-safe formulas holding only `true` and `false`.
    pub fn new() -> Store {
        Store::with_semantics(Semantics::Cosafe)
    }

    /// A store of formulas under `semantics`, holding only `true` and `false`.
    pub fn with_semantics(semantics: Semantics) -> Store {
        let mut s = Store {
            nodes: Vec::new(),
            props: Vec::new(),
            sizes: Vec::new(),
            index: HashMap::new(),
            memo: HashMap::new(),
            implies_memo: HashMap::new(),
            semantics,
            sat_memo: HashMap::new(),
        };
        s.intern(Node::True);
        s.intern(Node::False);
        s
    }

    /// The semantics of this store's formulas.
    pub fn semantics(&self) -> Semantics {
        self.semantics
    }

    /// The number of formulas interned so far.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the store holds only `true` and `false`.
    pub fn is_empty(&self) -> bool {
        self.nodes.len() <= 2
    }

    /// The node of formula `f`.
    pub fn node(&self, f: FormulaId) -> &Node {
        &self.nodes[f.index()]
    }

    /// The propositions that occur in `f`.
    pub fn props(&self, f: FormulaId) -> Label {
        self.props[f.index()]
    }

    /// The number of nodes of `f` as a tree.
    pub fn size(&self, f: FormulaId) -> u32 {
        self.sizes[f.index()]
    }

    fn intern(&mut self, node: Node) -> FormulaId {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let (props, size) = match &node {
            Node::True | Node::False => (Label::EMPTY, 1),
            Node::Prop(p) | Node::NotProp(p) => (Label::single(*p), 1),
            Node::And(xs) | Node::Or(xs) => xs.iter().fold((Label::EMPTY, 1), |(l, n), x| {
                (Label(l.0 | self.props(*x).0), n + self.size(*x))
            }),
            Node::Next(a) | Node::WeakNext(a) => (self.props(*a), 1 + self.size(*a)),
            Node::Until(a, b) | Node::Release(a, b) => (
                Label(self.props(*a).0 | self.props(*b).0),
                1 + self.size(*a) + self.size(*b),
            ),
        };
        let id = FormulaId(self.nodes.len() as u32);
        self.nodes.push(node.clone());
        self.props.push(props);
        self.sizes.push(size);
        self.index.insert(node, id);
        id
    }

    /// `p`.
    pub fn prop(&mut self, p: Prop) -> FormulaId {
        self.intern(Node::Prop(p))
    }

    /// `!p`.
    pub fn not_prop(&mut self, p: Prop) -> FormulaId {
        self.intern(Node::NotProp(p))
    }

    /// `X a`, with `X false = false`, and `X true = true` over infinite traces
    /// (co-safe and LTL; under LTLf, `X true` says that the trace goes on, and
    /// stays).
    pub fn next(&mut self, a: FormulaId) -> FormulaId {
        if a == Store::FALSE || (a == Store::TRUE && self.semantics != Semantics::Ltlf) {
            return a;
        }
        self.intern(Node::Next(a))
    }

    /// `WX a` (weak next), with `WX true = true`; `WX false` says that this is the
    /// last step, and stays. Over infinite traces (LTL) there is no last step and
    /// `WX a` is `X a`.
    pub fn weak_next(&mut self, a: FormulaId) -> FormulaId {
        if self.semantics == Semantics::Ltl {
            return self.next(a);
        }
        if a == Store::TRUE {
            return a;
        }
        self.intern(Node::WeakNext(a))
    }

    /// `a R b`, simplified: `a R true = true`, `a R false = false`,
    /// `true R b = b`, `a R a = a`, `G G b = G b`.
    pub fn release(&mut self, a: FormulaId, b: FormulaId) -> FormulaId {
        if b == Store::TRUE || b == Store::FALSE || a == Store::TRUE || a == b {
            return b;
        }
        if a == Store::FALSE {
            if let Node::Release(Store::FALSE, _) = self.node(b) {
                return b;
            }
        }
        self.intern(Node::Release(a, b))
    }

    /// `G a`, that is `false R a`.
    pub fn always(&mut self, a: FormulaId) -> FormulaId {
        self.release(Store::FALSE, a)
    }

    /// `a U b`, simplified: `a U true = true`, `a U false = false`,
    /// `false U b = b`, `a U a = a`, `F F b = F b`.
    pub fn until(&mut self, a: FormulaId, b: FormulaId) -> FormulaId {
        if b == Store::TRUE || b == Store::FALSE || a == Store::FALSE || a == b {
            return b;
        }
        if a == Store::TRUE {
            if let Node::Until(Store::TRUE, _) = self.node(b) {
                return b;
            }
        }
        self.intern(Node::Until(a, b))
    }

    /// `F a`, that is `true U a`.
    pub fn eventually(&mut self, a: FormulaId) -> FormulaId {
        self.until(Store::TRUE, a)
    }

    /// `a & b`.
    pub fn and2(&mut self, a: FormulaId, b: FormulaId) -> FormulaId {
        self.and(vec![a, b])
    }

    /// `a | b`.
    pub fn or2(&mut self, a: FormulaId, b: FormulaId) -> FormulaId {
        self.or(vec![a, b])
    }

    /// The conjunction of `xs` (`true` when empty).
    pub fn and(&mut self, xs: Vec<FormulaId>) -> FormulaId {
        self.junction(xs, true)
    }

    /// The disjunction of `xs` (`false` when empty).
    pub fn or(&mut self, xs: Vec<FormulaId>) -> FormulaId {
        self.junction(xs, false)
    }

    /// The members of `f` when it is a conjunction (`is_and`) or disjunction.
    fn members(&self, f: FormulaId, is_and: bool) -> Option<&[FormulaId]> {
        match (self.node(f), is_and) {
            (Node::And(xs), true) | (Node::Or(xs), false) => Some(xs),
            _ => None,
        }
    }

    /// Builds a conjunction (`is_and`) or a disjunction. The result depends only on
    /// the set of flattened members, so rebuilding a printed formula gives it back.
    ///
    /// Besides constants, flattening, sorting, deduplication and subsumption, each
    /// member is simplified in the context of the others: in `a | g`, the occurrences
    /// of `a` (and `true` for `!a`, when `a` is a proposition) at Boolean positions of
    /// `g` (not under `X` or `U`) are replaced by `false`, since `g` only matters where
    /// `a` is false; dually `a & g` puts `true` for `a` in `g`. This is what keeps
    /// progression finite on formulas like `F c U (a U b)`, whose progressions would
    /// otherwise nest `a U b | (F c & (a U b | (F c & ...)))` without end. The rules
    /// are applied until none changes the members, so the result is a fixed point and
    /// building it again from its members gives it back.
    fn junction(&mut self, xs: Vec<FormulaId>, is_and: bool) -> FormulaId {
        let (unit, zero) = if is_and {
            (Store::TRUE, Store::FALSE)
        } else {
            (Store::FALSE, Store::TRUE)
        };
        let mut xs = xs;
        loop {
            let mut flat = Vec::with_capacity(xs.len());
            for x in xs {
                match self.members(x, is_and) {
                    Some(ms) => flat.extend_from_slice(ms),
                    None => flat.push(x),
                }
            }
            if flat.contains(&zero) {
                return zero;
            }
            flat.retain(|&x| x != unit);
            flat.sort_unstable();
            flat.dedup();
            // p and !p together.
            for &x in &flat {
                if let Node::Prop(p) = self.node(x) {
                    let neg = Node::NotProp(*p);
                    if let Some(n) = self.index.get(&neg) {
                        if flat.binary_search(n).is_ok() {
                            return zero;
                        }
                    }
                }
            }
            // Subsumption (which includes absorption, a & (a | b) = a): in a
            // conjunction, drop a member implied by another; in a disjunction, a
            // member that implies another. Of two members that imply each other, the
            // larger id goes.
            let redundant: Vec<bool> = flat
                .iter()
                .map(|&c| {
                    flat.iter().any(|&m| {
                        m != c && {
                            let (strong, weak) = if is_and { (m, c) } else { (c, m) };
                            self.implies(strong, weak, 8)
                                && (m < c || !self.implies(weak, strong, 8))
                        }
                    })
                })
                .collect();
            let mut i = 0;
            flat.retain(|_| {
                i += 1;
                !redundant[i - 1]
            });
            if flat.len() < 2 {
                return flat.first().copied().unwrap_or(unit);
            }
            match self.in_context(&flat, is_and) {
                Some(changed) => xs = changed,
                None => {
                    let b = flat.into_boxed_slice();
                    return self.intern(if is_and { Node::And(b) } else { Node::Or(b) });
                }
            }
        }
    }

    /// Simplifies each member of the junction `flat` (sorted) in the context of the
    /// others (see [`Store::junction`]); `None` when no member changes. Each member
    /// only has smaller members replaced inside it, so the members stay equivalent as
    /// a whole even though they are rewritten at once.
    fn in_context(&mut self, flat: &[FormulaId], is_and: bool) -> Option<Vec<FormulaId>> {
        // A member can only occur inside a member with more Boolean structure, so
        // there is nothing to do unless some member is itself a junction.
        if !flat
            .iter()
            .any(|&m| matches!(self.node(m), Node::And(_) | Node::Or(_)))
        {
            return None;
        }
        let (known, other) = if is_and {
            (Store::TRUE, Store::FALSE)
        } else {
            (Store::FALSE, Store::TRUE)
        };
        // (formula, value in context), sorted by formula.
        let mut subst: Vec<(FormulaId, FormulaId)> = Vec::with_capacity(flat.len());
        for &m in flat {
            subst.push((m, known));
            let neg = match self.node(m) {
                Node::Prop(p) => self.index.get(&Node::NotProp(*p)),
                Node::NotProp(p) => self.index.get(&Node::Prop(*p)),
                _ => None,
            };
            if let Some(&n) = neg {
                subst.push((n, other));
            }
        }
        subst.sort_unstable();
        let mut out = flat.to_vec();
        let mut changed = false;
        for x in out.iter_mut() {
            let y = match self.node(*x).clone() {
                Node::And(ms) | Node::Or(ms) => {
                    let is_and_x = matches!(self.node(*x), Node::And(_));
                    self.substitute_members(*x, &ms, is_and_x, &subst)
                }
                _ => *x,
            };
            if y != *x {
                *x = y;
                changed = true;
            }
        }
        changed.then_some(out)
    }

    /// `f` (a junction with members `ms`) with the formulas of `subst` replaced at
    /// Boolean positions.
    fn substitute_members(
        &mut self,
        f: FormulaId,
        ms: &[FormulaId],
        is_and: bool,
        subst: &[(FormulaId, FormulaId)],
    ) -> FormulaId {
        let mut changed = false;
        let ys: Vec<FormulaId> = ms
            .iter()
            .map(|&m| {
                let y = self.substitute(m, subst);
                changed |= y != m;
                y
            })
            .collect();
        if !changed {
            return f;
        }
        self.junction(ys, is_and)
    }

    fn substitute(&mut self, f: FormulaId, subst: &[(FormulaId, FormulaId)]) -> FormulaId {
        if let Ok(i) = subst.binary_search_by_key(&f, |&(g, _)| g) {
            return subst[i].1;
        }
        match self.node(f).clone() {
            Node::And(ms) => self.substitute_members(f, &ms, true, subst),
            Node::Or(ms) => self.substitute_members(f, &ms, false, subst),
            _ => f,
        }
    }

    /// A sound, incomplete syntactic check that `a` implies `b` (every trace that
    /// satisfies `a` satisfies `b`), looking at most `depth` levels down.
    pub fn implies(&mut self, a: FormulaId, b: FormulaId, depth: u32) -> bool {
        if a == b || b == Store::TRUE || a == Store::FALSE {
            return true;
        }
        if depth == 0 {
            return false;
        }
        if let Some(&r) = self.implies_memo.get(&(a, b, depth)) {
            return r;
        }
        let r = self.implies_uncached(a, b, depth - 1);
        self.implies_memo.insert((a, b, depth), r);
        r
    }

    fn implies_uncached(&mut self, a: FormulaId, b: FormulaId, d: u32) -> bool {
        match (self.node(a).clone(), self.node(b).clone()) {
            (Node::Or(xs), _) => xs.iter().all(|&x| self.implies(x, b, d)),
            (_, Node::And(ys)) => ys.iter().all(|&y| self.implies(a, y, d)),
            (Node::And(xs), _) if xs.iter().any(|&x| self.implies(x, b, d)) => true,
            (_, Node::Or(ys)) if ys.iter().any(|&y| self.implies(a, y, d)) => true,
            (Node::Next(x), Node::Next(y) | Node::WeakNext(y))
            | (Node::WeakNext(x), Node::WeakNext(y)) => self.implies(x, y, d),
            // x1 U y1 implies x2 U y2 when x1 implies x2, and y1 implies y2 or the
            // whole of x2 U y2 (x2 holds until y1, from where x2 U y2 holds).
            (Node::Until(x1, y1), Node::Until(x2, y2))
                if self.implies(x1, x2, d)
                    && (self.implies(y1, y2, d) || self.implies(y1, b, d)) =>
            {
                true
            }
            // Anything that implies e implies c U e.
            (_, Node::Until(_, y)) => self.implies(a, y, d),
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn props(n: u8) -> (Store, Vec<FormulaId>) {
        let mut s = Store::new();
        let ps = (0..n).map(|i| s.prop(Prop(i))).collect();
        (s, ps)
    }

    #[test]
    fn constants_fold_and_junctions_flatten_sort_dedup() {
        let (mut s, p) = props(3);
        assert_eq!(s.and2(Store::TRUE, p[0]), p[0]);
        assert_eq!(s.and2(Store::FALSE, p[0]), Store::FALSE);
        assert_eq!(s.or2(Store::TRUE, p[0]), Store::TRUE);
        let ab = s.and2(p[0], p[1]);
        let ba = s.and2(p[1], p[0]);
        assert_eq!(ab, ba);
        let abc1 = s.and2(ab, p[2]);
        let bc = s.and2(p[1], p[2]);
        let abc2 = s.and(vec![p[0], bc, p[0]]);
        assert_eq!(abc1, abc2);
        let np = s.not_prop(Prop(0));
        assert_eq!(s.and2(p[0], np), Store::FALSE);
        assert_eq!(s.or2(p[0], np), Store::TRUE);
    }

    #[test]
    fn absorption() {
        let (mut s, p) = props(3);
        let a_or_b = s.or2(p[0], p[1]);
        assert_eq!(s.and2(p[0], a_or_b), p[0]);
        let a_and_b = s.and2(p[0], p[1]);
        assert_eq!(s.or2(p[0], a_and_b), p[0]);
        let abc = s.and(vec![p[0], p[1], p[2]]);
        assert_eq!(s.or2(a_and_b, abc), a_and_b);
    }

    #[test]
    fn temporal_simplifications() {
        let (mut s, p) = props(2);
        assert_eq!(s.next(Store::TRUE), Store::TRUE);
        assert_eq!(s.until(p[0], Store::TRUE), Store::TRUE);
        assert_eq!(s.until(Store::FALSE, p[1]), p[1]);
        let fb = s.eventually(p[1]);
        assert_eq!(s.eventually(fb), fb);
    }

    #[test]
    fn progression_of_a_sequence() {
        let (mut s, p) = props(2);
        let fb = s.eventually(p[1]);
        let a_fb = s.and2(p[0], fb);
        let task = s.eventually(a_fb);
        assert_eq!(s.progress(task, Label::EMPTY), task);
        assert_eq!(s.progress(task, Label(0b01)), fb);
        assert_eq!(s.progress(fb, Label(0b10)), Store::TRUE);
        // b before a does not count.
        assert_eq!(s.progress(task, Label(0b10)), task);
        let (f, n) = s.progress_trace(task, &[Label(0b10), Label(0b01), Label(0), Label(0b10)]);
        assert_eq!((f, n), (Store::TRUE, 4));
    }
}
