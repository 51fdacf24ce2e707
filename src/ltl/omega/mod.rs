//! LTL over infinite traces: lasso words, their direct semantics, and the
//! limit-deterministic Büchi automaton (LDBA) of a formula.
//!
//! A formula of a store of [`Semantics::Ltl`](super::Semantics::Ltl) is read over
//! infinite traces. Progression ([`Store::progress`](super::Store::progress)) is
//! then the "after" function of Esparza, Křetínský and Sickert ("A unified
//! translation of linear temporal logic to ω-automata", J. ACM 2020): a trace
//! `σ₀σ₁σ₂…` satisfies `φ` exactly when `σ₁σ₂…` satisfies `progress(φ, σ₀)`.
//!
//! - [`Lasso`] and [`lasso_satisfies`]: the decision procedure for lasso words
//!   `u · v^ω`, evaluated on the syntax tree over the finitely many positions of
//!   the lasso (`U` and `F` as least fixpoints, `R`, `W` and `G` as greatest ones);
//!   it shares nothing with the automaton.
//! - [`Ldba::build`]: the automaton. Its initial part is progression; from each of
//!   its states a jump guesses which `G`-subformulas hold from then on, and leads
//!   into a deterministic accepting part that checks the guess (see `build.rs`).
//!   Acceptance is transition-based Büchi: a run is accepting when it takes
//!   accepting transitions infinitely often.
//! - [`Ldba::to_hoa`] and [`Ldba::from_hoa`]: the automaton in the HOA format (v1),
//!   written and read back, with the check that what is read is
//!   limit-deterministic.
//! - [`TaskLdba`]: the automata of a task set side by side over an environment's
//!   labels, equal states merged across tasks: the sub-tasks of learning.

mod build;
mod hoa;
mod lasso;
mod tasks;

use std::collections::HashMap;

use thiserror::Error;

pub use hoa::HoaError;
pub use lasso::{lasso_satisfies, Lasso};
pub use tasks::{NotCovered, TaskLdba};

/// The most states an automaton built by [`Ldba::build`] may have before the
/// construction stops with [`LdbaError::TooManyStates`].
pub const MAX_LDBA_STATES: usize = 20_000;

/// The most propositions an [`Ldba`] may have: its transitions are tabulated for
/// each of the 2^n letters.
pub const MAX_LDBA_PROPS: usize = 12;

/// The most distinct `G`-subformulas (counting the `G b` inside every `a R b`) a
/// state of the initial part may have: the jumps from it guess a subset of them.
pub const MAX_GUESSED: usize = 10;

/// An error in building an [`Ldba`] from a formula.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum LdbaError {
    /// The formula has too many propositions to tabulate every letter.
    #[error(
        "the formula uses {0} propositions: too many for its limit-deterministic \
         automaton (at most {MAX_LDBA_PROPS})"
    )]
    TooManyProps(usize),
    /// The formula is not one of a store of [`Semantics::Ltl`](super::Semantics::Ltl).
    #[error("the limit-deterministic automaton is built from formulas read with --semantics ltl")]
    NotLtl,
    /// A state of the initial part has too many `G`-subformulas to guess from.
    #[error(
        "the state `{state}` has {count} G-subformulas (each `a R b` holds one): too many \
         to guess which hold from now on (at most {MAX_GUESSED})"
    )]
    TooManyGuesses {
        /// The state, as a formula.
        state: String,
        /// Its `G`-subformulas.
        count: usize,
    },
    /// The automaton grew past [`MAX_LDBA_STATES`].
    #[error(
        "the limit-deterministic automaton of this formula has more than \
         {MAX_LDBA_STATES} states (the limit); it stopped at `{state}`"
    )]
    TooManyStates {
        /// The state being added when the construction stopped.
        state: String,
    },
}

/// A transition of an [`Ldba`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LdbaEdge {
    /// The state it leads to.
    pub to: usize,
    /// Whether it is accepting (Büchi: a run must take accepting transitions
    /// infinitely often).
    pub accepting: bool,
}

/// A state of an [`Ldba`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LdbaState {
    /// A name for people: the formula (initial part) or the obligations
    /// (accepting part) it stands for, or the name an HOA file gave it.
    pub name: String,
    /// Whether it belongs to the accepting part: it is reachable from a cycle
    /// through an accepting transition (and so has at most one successor on every
    /// letter).
    pub accepting_part: bool,
}

/// A limit-deterministic Büchi automaton with transition-based acceptance over the
/// letters of its propositions.
///
/// Letter `l` (from 0 to 2^n - 1) is the set of propositions `i` whose bit `i` is
/// set. The accepting part is the set of states reachable from a cycle through an
/// accepting transition: its states have at most one successor on every letter
/// (the automaton is limit-deterministic), and every cycle that accepts lies in
/// it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ldba {
    props: Vec<String>,
    states: Vec<LdbaState>,
    initial: Vec<usize>,
    /// `delta[q][l]`: the transitions of state `q` on letter `l`, sorted.
    delta: Vec<Vec<Vec<LdbaEdge>>>,
}

impl Ldba {
    /// The propositions, proposition `i` being bit `i` of a letter.
    pub fn props(&self) -> &[String] {
        &self.props
    }

    /// The number of letters, 2^(number of propositions).
    pub fn num_letters(&self) -> usize {
        1 << self.props.len()
    }

    /// The states.
    pub fn states(&self) -> &[LdbaState] {
        &self.states
    }

    /// The initial states.
    pub fn initial(&self) -> &[usize] {
        &self.initial
    }

    /// The transitions of state `q` on `letter`.
    pub fn successors(&self, q: usize, letter: usize) -> &[LdbaEdge] {
        &self.delta[q][letter]
    }

    /// The number of transitions (one per state, letter and successor).
    pub fn num_transitions(&self) -> usize {
        self.delta.iter().flatten().map(Vec::len).sum()
    }

    /// The states of the accepting part.
    pub fn num_accepting_part(&self) -> usize {
        self.states.iter().filter(|s| s.accepting_part).count()
    }

    /// Whether the automaton accepts the lasso word `prefix · cycle^ω` (letters as
    /// in [`Ldba::num_letters`]; `cycle` not empty): whether the product of the
    /// automaton with the positions of the lasso has, reachable from an initial
    /// state at position 0, a cycle through an accepting transition.
    pub fn accepts_lasso(&self, prefix: &[usize], cycle: &[usize]) -> bool {
        assert!(!cycle.is_empty(), "a lasso's cycle has at least one letter");
        let len = prefix.len() + cycle.len();
        let letter = |p: usize| {
            if p < prefix.len() {
                prefix[p]
            } else {
                cycle[p - prefix.len()]
            }
        };
        let next = |p: usize| if p + 1 < len { p + 1 } else { prefix.len() };
        // Product nodes (state, position), numbered as they are reached.
        let mut index: HashMap<(usize, usize), usize> = HashMap::new();
        let mut nodes = Vec::new();
        let mut succ: Vec<Vec<(usize, bool)>> = Vec::new();
        for &q in &self.initial {
            if index.insert((q, 0), nodes.len()).is_none() {
                nodes.push((q, 0));
            }
        }
        let mut i = 0;
        while i < nodes.len() {
            let (q, p) = nodes[i];
            let mut out = Vec::new();
            for e in &self.delta[q][letter(p)] {
                let key = (e.to, next(p));
                let j = *index.entry(key).or_insert(nodes.len());
                if j == nodes.len() {
                    nodes.push(key);
                }
                out.push((j, e.accepting));
            }
            succ.push(out);
            i += 1;
        }
        let comp = sccs(nodes.len(), |v| succ[v].iter().map(|&(w, _)| w).collect());
        succ.iter()
            .enumerate()
            .any(|(v, out)| out.iter().any(|&(w, acc)| acc && comp[v] == comp[w]))
    }

    /// Checks that the automaton is limit-deterministic: every state reachable from
    /// a cycle through an accepting transition has at most one successor on every
    /// letter. `Err((state, letter))` names a state that has two.
    pub fn check_limit_deterministic(&self) -> Result<(), (usize, usize)> {
        let part = self.accepting_reach();
        for (q, _) in part.iter().enumerate().filter(|(_, &p)| p) {
            if let Some(l) = (0..self.num_letters()).find(|&l| self.delta[q][l].len() > 1) {
                return Err((q, l));
            }
        }
        Ok(())
    }

    /// Removes the states from which no accepting run starts and merges bisimilar
    /// states (as [`Ldba::build`] does), for an automaton read from a file: the
    /// language stays the same. An automaton with neither (one [`Ldba::build`]
    /// made, written and read back) stays exactly as it is, its states in their
    /// order.
    pub fn reduce(&mut self) {
        let comp = sccs(self.states.len(), |q| self.all_successors(q));
        if self.live_states(&comp).iter().any(|&l| !l) {
            self.trim();
        }
        self.merge();
        self.mark_accepting_part();
    }

    /// Marks as the accepting part the states reachable from a cycle through an
    /// accepting transition.
    fn mark_accepting_part(&mut self) {
        let part = self.accepting_reach();
        for (s, p) in self.states.iter_mut().zip(part) {
            s.accepting_part = p;
        }
    }

    /// Which states are reachable from a cycle through an accepting transition.
    fn accepting_reach(&self) -> Vec<bool> {
        let n = self.states.len();
        let comp = sccs(n, |q| self.all_successors(q));
        let mut stack: Vec<usize> = (0..n)
            .filter(|&q| {
                self.delta[q]
                    .iter()
                    .flatten()
                    .any(|e| e.accepting && comp[e.to] == comp[q])
            })
            .collect();
        let mut seen = vec![false; n];
        for &q in &stack {
            seen[q] = true;
        }
        while let Some(q) = stack.pop() {
            for r in self.all_successors(q) {
                if !seen[r] {
                    seen[r] = true;
                    stack.push(r);
                }
            }
        }
        seen
    }

    /// The successors of `q` on any letter, each once.
    fn all_successors(&self, q: usize) -> Vec<usize> {
        let mut out: Vec<usize> = self.delta[q].iter().flatten().map(|e| e.to).collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The letter `l` as the names of its propositions, comma-separated.
    pub fn letter_names(&self, l: usize) -> String {
        let names: Vec<&str> = (0..self.props.len())
            .filter(|&i| l >> i & 1 == 1)
            .map(|i| self.props[i].as_str())
            .collect();
        names.join(",")
    }

    /// Removes the states from which no accepting run starts (no cycle through an
    /// accepting transition is reachable), keeping at least one initial state, and
    /// renumbers the rest in the order they are reached from the initial states.
    fn trim(&mut self) {
        let n = self.states.len();
        let comp = sccs(n, |q| self.all_successors(q));
        let live = self.live_states(&comp);
        let mut order: Vec<usize> = self.initial.iter().copied().filter(|&q| live[q]).collect();
        if order.is_empty() {
            order.push(self.initial[0]);
        }
        let mut new: Vec<Option<usize>> = vec![None; n];
        for (i, &q) in order.iter().enumerate() {
            new[q] = Some(i);
        }
        let initial = order.clone();
        let mut i = 0;
        while i < order.len() {
            for r in self.all_successors(order[i]) {
                if live[r] && new[r].is_none() {
                    new[r] = Some(order.len());
                    order.push(r);
                }
            }
            i += 1;
        }
        self.renumber(&order, &new);
        self.initial = initial.iter().map(|&q| new[q].unwrap()).collect();
    }

    /// Which states start an accepting run: those from which a cycle through an
    /// accepting transition is reachable (`comp`: the strongly connected
    /// components).
    fn live_states(&self, comp: &[usize]) -> Vec<bool> {
        let n = self.states.len();
        let mut live: Vec<bool> = (0..n)
            .map(|q| {
                self.delta[q]
                    .iter()
                    .flatten()
                    .any(|e| e.accepting && comp[e.to] == comp[q])
            })
            .collect();
        // Backward closure: a state is live when a successor is.
        let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
        for q in 0..n {
            for r in self.all_successors(q) {
                preds[r].push(q);
            }
        }
        let mut stack: Vec<usize> = (0..n).filter(|&q| live[q]).collect();
        while let Some(r) = stack.pop() {
            for &q in &preds[r] {
                if !live[q] {
                    live[q] = true;
                    stack.push(q);
                }
            }
        }
        live
    }

    /// Keeps the states `order` (old numbers), `new[old]` being their new numbers;
    /// transitions to dropped states go.
    fn renumber(&mut self, order: &[usize], new: &[Option<usize>]) {
        let mut delta = Vec::with_capacity(order.len());
        let mut states = Vec::with_capacity(order.len());
        for &q in order {
            let row: Vec<Vec<LdbaEdge>> = self.delta[q]
                .iter()
                .map(|es| {
                    let mut v: Vec<LdbaEdge> = es
                        .iter()
                        .filter_map(|e| {
                            new[e.to].map(|to| LdbaEdge {
                                to,
                                accepting: e.accepting,
                            })
                        })
                        .collect();
                    v.sort_unstable();
                    v.dedup();
                    v
                })
                .collect();
            delta.push(row);
            states.push(self.states[q].clone());
        }
        self.delta = delta;
        self.states = states;
    }

    /// Merges bisimilar states: those whose transitions, letter by letter, have the
    /// same acceptance and lead to merged states (signature refinement to the
    /// coarsest such partition). The language stays the same, and so does limit
    /// determinism: a state merged with a deterministic one has, on every letter,
    /// successors in one class at most. Each class keeps its first state's name;
    /// the accepting part is to be marked again.
    fn merge(&mut self) {
        let (class, order) = bisimilar_classes(&self.delta);
        let new: Vec<Option<usize>> = class.into_iter().map(Some).collect();
        self.renumber(&order, &new);
        let mut initial: Vec<usize> = self.initial.iter().map(|&q| new[q].unwrap()).collect();
        initial.sort_unstable();
        initial.dedup();
        self.initial = initial;
    }
}

/// The transitions of a state, letter by letter, as (class of the successor,
/// accepting), sorted.
type Signature = Vec<Vec<(usize, bool)>>;

/// Signature refinement of the states of `delta` (each state's transitions,
/// letter by letter) to the coarsest partition in which the states of a class
/// have, on every letter, transitions of the same acceptance into the same
/// classes: each state's class, the classes numbered in the order of their first
/// states, and those first states.
fn bisimilar_classes(delta: &[Vec<Vec<LdbaEdge>>]) -> (Vec<usize>, Vec<usize>) {
    let n = delta.len();
    let mut block: Vec<usize> = vec![0; n];
    let mut count = 1;
    loop {
        let mut ids: HashMap<(usize, Signature), usize> = HashMap::new();
        let next: Vec<usize> = (0..n)
            .map(|q| {
                let sig: Signature = delta[q]
                    .iter()
                    .map(|es| {
                        let mut v: Vec<(usize, bool)> =
                            es.iter().map(|e| (block[e.to], e.accepting)).collect();
                        v.sort_unstable();
                        v.dedup();
                        v
                    })
                    .collect();
                let k = ids.len();
                *ids.entry((block[q], sig)).or_insert(k)
            })
            .collect();
        let new_count = ids.len();
        block = next;
        if new_count == count {
            break;
        }
        count = new_count;
    }
    // A class is numbered when its first state is met, so class b's first state
    // is the b-th one found.
    let mut order = Vec::with_capacity(count);
    for (q, &b) in block.iter().enumerate() {
        if b == order.len() {
            order.push(q);
        }
    }
    (block, order)
}

/// The strongly connected components of the graph on `0..n` with successors
/// `succ`: `comp[v]` numbers the component of `v` (Tarjan's algorithm, without
/// recursion).
fn sccs(n: usize, succ: impl Fn(usize) -> Vec<usize>) -> Vec<usize> {
    const NONE: usize = usize::MAX;
    let mut index = vec![NONE; n];
    let mut low = vec![0; n];
    let mut comp = vec![NONE; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut counter = 0;
    let mut ncomp = 0;
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        // (vertex, its successors, the next one to visit)
        let mut call: Vec<(usize, Vec<usize>, usize)> = vec![(root, succ(root), 0)];
        index[root] = counter;
        low[root] = counter;
        counter += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some((v, ws, i)) = call.last_mut() {
            let v = *v;
            if *i < ws.len() {
                let w = ws[*i];
                *i += 1;
                if index[w] == NONE {
                    index[w] = counter;
                    low[w] = counter;
                    counter += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    call.push((w, succ(w), 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            call.pop();
            if let Some((u, _, _)) = call.last() {
                low[*u] = low[*u].min(low[v]);
            }
            if low[v] == index[v] {
                while let Some(w) = stack.pop() {
                    on_stack[w] = false;
                    comp[w] = ncomp;
                    if w == v {
                        break;
                    }
                }
                ncomp += 1;
            }
        }
    }
    comp
}

#[cfg(test)]
mod tests;
