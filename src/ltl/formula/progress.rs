//! Progression and what is read from it: one step, a whole trace, a formula's
//! value at a trace's last step, and the satisfiability of an LTLf formula.

use std::collections::HashMap;

use super::{FormulaId, Node, Semantics, Store, TraceStatus};
use crate::ltl::vocab::Label;

impl Store {
    /// Progression prog(σ, f) (Bacchus & Kabanza), memoised on (formula, label).
    pub fn progress(&mut self, f: FormulaId, label: Label) -> FormulaId {
        let label = label.restrict(self.props(f));
        if let Some(&r) = self.memo.get(&(f, label)) {
            return r;
        }
        let r = match self.node(f).clone() {
            Node::True | Node::False => f,
            Node::Prop(p) => self.constant(label.contains(p)),
            Node::NotProp(p) => self.constant(!label.contains(p)),
            Node::And(xs) => {
                let ys = xs.iter().map(|&x| self.progress(x, label)).collect();
                self.and(ys)
            }
            Node::Or(xs) => {
                let ys = xs.iter().map(|&x| self.progress(x, label)).collect();
                self.or(ys)
            }
            Node::Next(a) | Node::WeakNext(a) => a,
            Node::Until(a, b) => {
                let pb = self.progress(b, label);
                let pa = self.progress(a, label);
                let keep = self.and2(pa, f);
                self.or2(pb, keep)
            }
            Node::Release(a, b) => {
                let pb = self.progress(b, label);
                let pa = self.progress(a, label);
                let stop = self.or2(pa, f);
                self.and2(pb, stop)
            }
        };
        self.memo.insert((f, label), r);
        r
    }

    /// Whether a finite trace whose last step has `label` satisfies `f` from that
    /// step: the end-of-trace rules of LTLf (`X a` and `a U b` need more steps
    /// unless `b` holds now, `WX a` and `a R b` hold at the end once `b` does).
    /// The trace so far satisfies task `f₀` exactly when the formula reached before
    /// its last label accepts that label here: `σ₀…σₖ ⊨ f₀` iff
    /// `accepts_last(fₖ, σₖ)`, with `fᵢ₊₁ = progress(fᵢ, σᵢ)`.
    pub fn accepts_last(&self, f: FormulaId, label: Label) -> bool {
        match self.node(f) {
            Node::True => true,
            Node::False => false,
            Node::Prop(p) => label.contains(*p),
            Node::NotProp(p) => !label.contains(*p),
            Node::And(xs) => xs.iter().all(|&x| self.accepts_last(x, label)),
            Node::Or(xs) => xs.iter().any(|&x| self.accepts_last(x, label)),
            Node::Next(_) => false,
            Node::WeakNext(_) => true,
            Node::Until(_, b) | Node::Release(_, b) => self.accepts_last(*b, label),
        }
    }

    /// Whether some non-empty finite trace satisfies `f` under LTLf: a search over
    /// the progressions of `f` and every label of their propositions, memoised.
    /// `None` when the search would take more than `budget` progressions (or a
    /// formula has more than 20 propositions), so the answer is unknown.
    pub fn satisfiable_finite(&mut self, f: FormulaId, budget: usize) -> Option<bool> {
        if let Some(&r) = self.sat_memo.get(&f) {
            return Some(r);
        }
        // Forward search; a state is satisfiable when some label accepts it at the
        // end or leads to a satisfiable state.
        let mut seen: HashMap<FormulaId, usize> = HashMap::from([(f, 0)]);
        let mut order = vec![f];
        let mut succ: Vec<Vec<usize>> = Vec::new();
        let mut good: Vec<bool> = Vec::new();
        let mut spent = 0usize;
        let mut i = 0;
        while i < order.len() {
            let g = order[i];
            i += 1;
            let mut out = Vec::new();
            let known = self.sat_memo.get(&g).copied();
            let mut ok = known == Some(true);
            if known.is_none() {
                let bits: Vec<u8> = self.props(g).props().map(|p| p.0).collect();
                if bits.len() > 20 {
                    return None;
                }
                for k in 0u64..1 << bits.len() {
                    spent += 1;
                    if spent > budget {
                        return None;
                    }
                    let l = Label(
                        bits.iter()
                            .enumerate()
                            .filter(|(j, _)| k >> j & 1 == 1)
                            .fold(0u64, |l, (_, &b)| l | 1u64 << b),
                    );
                    if self.accepts_last(g, l) {
                        ok = true;
                        break;
                    }
                    let h = self.progress(g, l);
                    if h == Store::FALSE {
                        continue;
                    }
                    let next = order.len();
                    let j = *seen.entry(h).or_insert(next);
                    if j == next {
                        order.push(h);
                    }
                    out.push(j);
                }
            }
            succ.push(out);
            good.push(ok);
        }
        // Backward closure: satisfiable if a successor is.
        loop {
            let mut changed = false;
            for q in 0..order.len() {
                if !good[q] && succ[q].iter().any(|&r| good[r]) {
                    good[q] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for (q, &g) in order.iter().enumerate() {
            self.sat_memo.insert(g, good[q]);
        }
        Some(good[0])
    }

    /// Progresses `f` through every label of `trace` in turn, stopping at `true` or
    /// `false`. Returns the formula and the number of labels consumed.
    pub fn progress_trace(&mut self, mut f: FormulaId, trace: &[Label]) -> (FormulaId, usize) {
        for (i, &l) in trace.iter().enumerate() {
            if f == Store::TRUE || f == Store::FALSE {
                return (f, i);
            }
            f = self.progress(f, l);
        }
        (f, trace.len())
    }

    /// Under LTLf, `f` as a task still to do: `true` (whatever step comes next
    /// satisfies it) is `WX false` (the trace may end at the next step), which the
    /// next step satisfies whatever its label, and which is not `true`, the
    /// accepting state. Any other formula, and any formula under co-safe
    /// semantics, is itself.
    pub fn pending(&mut self, f: FormulaId) -> FormulaId {
        if f == Store::TRUE && self.semantics == Semantics::Ltlf {
            self.weak_next(Store::FALSE)
        } else {
            f
        }
    }

    /// One step of task `f` on `label` under the store's semantics: `true` when
    /// the task is satisfied at this step, `false` when it is falsified (under
    /// LTLf: by [`Store::satisfiable_finite`] with `budget`; co-safe: when it
    /// progresses to `false`), else the task still to do (progression, with
    /// [`Store::pending`]). Co-safe (and over infinite traces, LTL), this is
    /// [`Store::progress`].
    pub fn advance(&mut self, f: FormulaId, label: Label, budget: usize) -> FormulaId {
        if self.semantics != Semantics::Ltlf {
            return self.progress(f, label);
        }
        if self.accepts_last(f, label) {
            return Store::TRUE;
        }
        let g = self.progress(f, label);
        if g != Store::FALSE && self.satisfiable_finite(g, budget) == Some(false) {
            return Store::FALSE;
        }
        self.pending(g)
    }

    /// Reads `trace` against task `f` under the store's semantics, stopping at the
    /// first step that settles it: satisfied (co-safe: progressed to `true`; LTLf:
    /// the trace so far satisfies `f`) or falsified (co-safe: progressed to
    /// `false`; LTLf: no continuation can satisfy `f`, by
    /// [`Store::satisfiable_finite`] with `budget`). Steps count labels, from 1.
    pub fn check_trace(&mut self, f: FormulaId, trace: &[Label], budget: usize) -> TraceStatus {
        let ltlf = self.semantics == Semantics::Ltlf;
        // A co-safe task that is `true` or `false` is settled before any step.
        match f {
            Store::TRUE if !ltlf => return TraceStatus::Satisfied(0),
            Store::FALSE => return TraceStatus::Falsified(0),
            _ => {}
        }
        let mut f = f;
        for (i, &l) in trace.iter().enumerate() {
            if ltlf && self.accepts_last(f, l) {
                return TraceStatus::Satisfied(i + 1);
            }
            f = self.progress(f, l);
            if f == Store::TRUE && !ltlf {
                return TraceStatus::Satisfied(i + 1);
            }
            if f == Store::FALSE || (ltlf && self.satisfiable_finite(f, budget) == Some(false)) {
                return TraceStatus::Falsified(i + 1);
            }
        }
        TraceStatus::Pending(self.pending(f))
    }

    fn constant(&self, b: bool) -> FormulaId {
        if b {
            Store::TRUE
        } else {
            Store::FALSE
        }
    }
}
