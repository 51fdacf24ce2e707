//! Sub-task extraction (the paper's Algorithm 2) and the minimised automaton.
//!
//! Starting from the tasks, every formula is progressed over every label of the
//! alphabet until no new formula appears. The formulas and the table
//! (formula, label) → formula form a deterministic automaton; states with the same
//! future behaviour over every label are merged (Moore's partition refinement), so
//! equivalent sub-tasks are one state and the number of sub-tasks is the smallest
//! possible. Each state keeps the smallest of its formulas, for display.

use std::collections::HashMap;
use std::fmt::Write as _;

use thiserror::Error;

use super::formula::{FormulaId, Semantics, Store};
use super::vocab::{Label, Vocab};

/// The index of an automaton state.
pub type StateId = usize;

/// The most propositions over which [`Alphabet::AllLabels`] enumerates labels.
pub const MAX_ENUMERATED_PROPS: usize = 20;

/// The most formulas sub-task extraction may find before it gives up with
/// [`AutomatonError::TooManyStates`]. The store's simplification keeps progression
/// finite on every formula met so far, but the number of sub-tasks can be
/// exponential in the size of the tasks, and user input must never make the
/// extraction run without end.
pub const MAX_FORMULAS: usize = 100_000;

/// The most transitions (formulas × labels) sub-task extraction may tabulate.
pub const MAX_TRANSITIONS: usize = 1 << 24;

/// The labels over which sub-tasks are extracted.
#[derive(Clone, Debug)]
pub enum Alphabet {
    /// Every subset of the propositions that occur in the tasks (2^|P| labels).
    AllLabels,
    /// Only these labels (for instance, those an environment can produce).
    Labels(Vec<Label>),
}

/// An error in building an automaton.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum AutomatonError {
    /// Too many propositions to enumerate every label.
    #[error(
        "the tasks use {0} propositions: too many to enumerate all 2^{0} labels \
         (at most {MAX_ENUMERATED_PROPS}); extract over the environment's labels instead"
    )]
    TooManyProps(usize),
    /// No tasks.
    #[error("the task set is empty")]
    NoTasks,
    /// Tasks over infinite traces ([`Semantics::Ltl`]), which have no automaton of
    /// sub-tasks: their automaton is a limit-deterministic one
    /// ([`crate::ltl::Ldba`]).
    #[error(
        "infinite-trace tasks (--semantics ltl) have no automaton of sub-tasks by \
         progression: their sub-tasks are the states of their limit-deterministic \
         automata (see one with `lpopl ltl automaton FORMULA --semantics ltl`)"
    )]
    InfiniteTraces,
    /// Extraction found more formulas (or transitions) than the bound.
    #[error(
        "sub-task extraction stopped after {formulas} formulas over {labels} labels: \
         more than the limit of {MAX_FORMULAS} formulas and {MAX_TRANSITIONS} transitions"
    )]
    TooManyStates {
        /// The formulas found when extraction stopped.
        formulas: usize,
        /// The labels of the alphabet.
        labels: usize,
    },
}

/// A state of the automaton: a sub-task, or `true` / `false`.
#[derive(Clone, Debug)]
pub struct State {
    /// The smallest formula of this state.
    pub formula: FormulaId,
    /// That formula in the text syntax.
    pub text: String,
}

/// The class of a label (restricted to the mask), looked up on every step of
/// training and testing: a table indexed by the mask's bits when there are few of
/// them, else a hash map.
#[derive(Clone, Debug)]
enum ClassIndex {
    /// `table[i]`: the class of the label whose j-th mask bit is bit j of `i`
    /// (`u32::MAX`: not in the alphabet); `bits` are the mask's bit positions.
    Dense { bits: Vec<u8>, table: Vec<u32> },
    /// Classes by label.
    Sparse(HashMap<Label, u32>),
}

/// The most mask bits that [`ClassIndex::Dense`] indexes (a table of 4 096).
const DENSE_PROPS: usize = 12;

impl ClassIndex {
    fn new(mask: Label, classes: &[Label]) -> ClassIndex {
        let bits: Vec<u8> = mask.props().map(|p| p.0).collect();
        let numbered = classes.iter().enumerate().map(|(c, &l)| (l, c as u32));
        if bits.len() > DENSE_PROPS {
            return ClassIndex::Sparse(numbered.collect());
        }
        let mut table = vec![u32::MAX; 1 << bits.len()];
        for (l, c) in numbered {
            table[slot(&bits, l)] = c;
        }
        ClassIndex::Dense { bits, table }
    }

    /// The class of `label`, already restricted to the mask.
    #[inline]
    fn get(&self, label: Label) -> Option<usize> {
        match self {
            ClassIndex::Dense { bits, table } => match table[slot(bits, label)] {
                u32::MAX => None,
                c => Some(c as usize),
            },
            ClassIndex::Sparse(map) => map.get(&label).map(|&c| c as usize),
        }
    }
}

/// The dense table's slot of `label`: its bits at `bits`, packed.
#[inline]
fn slot(bits: &[u8], label: Label) -> usize {
    bits.iter()
        .enumerate()
        .fold(0, |i, (j, &b)| i | ((label.0 >> b) as usize & 1) << j)
}

/// The automaton of a task set: states Φ⁺ ∪ {true, false} and the transition table.
#[derive(Clone, Debug)]
pub struct Automaton {
    states: Vec<State>,
    tasks: Vec<StateId>,
    mask: Label,
    classes: Vec<Label>,
    class_index: ClassIndex,
    delta: Vec<u32>,
    of_formula: HashMap<FormulaId, StateId>,
    semantics: Semantics,
    /// The number of distinct formulas found before merging.
    pub unmerged: usize,
}

/// The labels of `alphabet` restricted to `mask`, each once: the automaton's
/// label classes.
fn label_classes(mask: Label, alphabet: &Alphabet) -> Result<Vec<Label>, AutomatonError> {
    Ok(match alphabet {
        Alphabet::AllLabels => {
            let bits: Vec<u64> = mask.props().map(|p| 1u64 << p.0).collect();
            if bits.len() > MAX_ENUMERATED_PROPS {
                return Err(AutomatonError::TooManyProps(bits.len()));
            }
            (0u64..1 << bits.len())
                .map(|i| {
                    Label(
                        bits.iter()
                            .enumerate()
                            .filter(|(j, _)| i >> j & 1 == 1)
                            .fold(0, |l, (_, b)| l | b),
                    )
                })
                .collect()
        }
        Alphabet::Labels(ls) => {
            let mut ls: Vec<Label> = ls.iter().map(|l| l.restrict(mask)).collect();
            ls.sort_unstable();
            ls.dedup();
            ls
        }
    })
}

/// What sub-task extraction finds: the formulas (0 and 1 are `true` and
/// `false`), their numbers, the table (formula, class) → formula, `[n][classes]`,
/// and the tasks as formulas of the table.
struct Explored {
    formulas: Vec<FormulaId>,
    index: HashMap<FormulaId, u32>,
    table: Vec<u32>,
    tasks: Vec<FormulaId>,
}

/// Algorithm 2: progresses the tasks over every class to a fixed point.
///
/// Under LTLf a transition goes to `true` when the trace that ends with its
/// label satisfies the formula, and a residual `true` (after `X true`, say:
/// whatever step comes next satisfies the task) is the sub-task `WX false`,
/// satisfied at the next step ([`Store::advance`]).
fn explore(
    store: &mut Store,
    tasks: &[FormulaId],
    classes: &[Label],
) -> Result<Explored, AutomatonError> {
    let nc = classes.len();
    let ltlf = store.semantics() == Semantics::Ltlf;
    let mut formulas = vec![Store::TRUE, Store::FALSE];
    let mut index: HashMap<FormulaId, u32> = HashMap::from([(Store::TRUE, 0), (Store::FALSE, 1)]);
    let tasks: Vec<FormulaId> = tasks
        .iter()
        .map(|&t| if ltlf { store.pending(t) } else { t })
        .collect();
    for &t in &tasks {
        if let std::collections::hash_map::Entry::Vacant(e) = index.entry(t) {
            e.insert(formulas.len() as u32);
            formulas.push(t);
        }
    }
    let mut table: Vec<u32> = Vec::new();
    let mut i = 0;
    while i < formulas.len() {
        if formulas.len() > MAX_FORMULAS || formulas.len().saturating_mul(nc) > MAX_TRANSITIONS {
            return Err(AutomatonError::TooManyStates {
                formulas: formulas.len(),
                labels: nc,
            });
        }
        let f = formulas[i];
        for &l in classes {
            if ltlf && store.accepts_last(f, l) {
                table.push(0);
                continue;
            }
            let mut g = store.progress(f, l);
            if ltlf {
                g = store.pending(g);
            }
            let next = formulas.len() as u32;
            let j = *index.entry(g).or_insert(next);
            if j == next {
                formulas.push(g);
            }
            table.push(j);
        }
        i += 1;
    }
    Ok(Explored {
        formulas,
        index,
        table,
        tasks,
    })
}

/// Moore's partition refinement of the table's n formulas (`[n][nc]`), starting
/// from {true}, {false}, {the rest}: each formula's block. Under LTLf the
/// sub-tasks from which `true` cannot be reached over the alphabet are
/// falsified: they start in the block of `false`.
fn refine(table: &[u32], n: usize, nc: usize, ltlf: bool) -> Vec<u32> {
    let dead = if ltlf {
        dead_states(table, nc)
    } else {
        vec![false; n]
    };
    let mut block: Vec<u32> = (0..n)
        .map(|q| if dead[q] { 1 } else { q.min(2) as u32 })
        .collect();
    let mut count = block.iter().collect::<std::collections::HashSet<_>>().len();
    loop {
        let mut sigs: HashMap<Vec<u32>, u32> = HashMap::new();
        let next_block: Vec<u32> = (0..n)
            .map(|q| {
                let mut sig = Vec::with_capacity(nc + 1);
                sig.push(block[q]);
                sig.extend(
                    table[q * nc..(q + 1) * nc]
                        .iter()
                        .map(|&r| block[r as usize]),
                );
                let len = sigs.len() as u32;
                *sigs.entry(sig).or_insert(len)
            })
            .collect();
        let new_count = sigs.len();
        block = next_block;
        if new_count == count {
            break;
        }
        count = new_count;
    }
    block
}

/// Numbers the blocks as states: true, false, then in order of discovery.
/// Returns each block's state and each state's representative, the smallest
/// formula of its block.
fn number_blocks(
    store: &Store,
    formulas: &[FormulaId],
    block: &[u32],
) -> (HashMap<u32, StateId>, Vec<usize>) {
    let mut state_of_block: HashMap<u32, StateId> = HashMap::new();
    let mut reps: Vec<usize> = Vec::new();
    for q in 0..formulas.len() {
        let s = *state_of_block.entry(block[q]).or_insert_with(|| {
            reps.push(q);
            reps.len() - 1
        });
        let r = reps[s];
        let key = |f: FormulaId| (store.size(f), f);
        if key(formulas[q]) < key(formulas[r]) {
            reps[s] = q;
        }
    }
    (state_of_block, reps)
}

impl Automaton {
    /// The accepting state, `true`.
    pub const TRUE: StateId = 0;
    /// The rejecting state, `false`.
    pub const FALSE: StateId = 1;

    /// Extracts the sub-tasks of `tasks` and builds the minimised automaton.
    ///
    /// Fails with [`AutomatonError::TooManyStates`] rather than run on when more
    /// than [`MAX_FORMULAS`] formulas or [`MAX_TRANSITIONS`] transitions appear, and
    /// with [`AutomatonError::InfiniteTraces`] on a store of [`Semantics::Ltl`].
    pub fn build(
        store: &mut Store,
        vocab: &Vocab,
        tasks: &[FormulaId],
        alphabet: &Alphabet,
    ) -> Result<Automaton, AutomatonError> {
        if tasks.is_empty() {
            return Err(AutomatonError::NoTasks);
        }
        if store.semantics() == Semantics::Ltl {
            return Err(AutomatonError::InfiniteTraces);
        }
        let mask = Label(tasks.iter().fold(0, |m, &t| m | store.props(t).0));
        let classes = label_classes(mask, alphabet)?;
        let nc = classes.len();
        let ltlf = store.semantics() == Semantics::Ltlf;
        let Explored {
            formulas,
            index,
            table,
            tasks,
        } = explore(store, tasks, &classes)?;
        let n = formulas.len();
        let unmerged = n - 2;
        let block = refine(&table, n, nc, ltlf);
        let (state_of_block, reps) = number_blocks(store, &formulas, &block);
        let state = |q: usize| state_of_block[&block[q]];
        let mut delta = vec![0u32; reps.len() * nc];
        for q in 0..n {
            let s = state(q);
            for c in 0..nc {
                delta[s * nc + c] = state(table[q * nc + c] as usize) as u32;
            }
        }
        let states = reps
            .iter()
            .map(|&q| State {
                formula: formulas[q],
                text: store.display(formulas[q], vocab).to_string(),
            })
            .collect();
        let of_formula = formulas
            .iter()
            .enumerate()
            .map(|(q, &f)| (f, state(q)))
            .collect();
        Ok(Automaton {
            states,
            tasks: tasks.iter().map(|t| state(index[t] as usize)).collect(),
            mask,
            class_index: ClassIndex::new(mask, &classes),
            classes,
            delta,
            of_formula,
            semantics: store.semantics(),
            unmerged,
        })
    }

    /// All states: `true` (0), `false` (1), then the sub-tasks.
    pub fn states(&self) -> &[State] {
        &self.states
    }

    /// The semantics of the tasks (that of the store it was built from).
    pub fn semantics(&self) -> Semantics {
        self.semantics
    }

    /// The number of states, `true` and `false` included.
    pub fn num_states(&self) -> usize {
        self.states.len()
    }

    /// The number of sub-tasks: the states other than `true` and `false`.
    pub fn num_subtasks(&self) -> usize {
        self.states.len() - 2
    }

    /// The sub-task states, in order.
    pub fn subtasks(&self) -> std::ops::Range<StateId> {
        2..self.states.len()
    }

    /// Whether `q` is `true` or `false`.
    pub fn is_terminal(q: StateId) -> bool {
        q < 2
    }

    /// The initial state of each task, in task order.
    pub fn tasks(&self) -> &[StateId] {
        &self.tasks
    }

    /// The propositions the tasks mention.
    pub fn mask(&self) -> Label {
        self.mask
    }

    /// The labels of the alphabet (restricted to [`Automaton::mask`]), one a class.
    pub fn classes(&self) -> &[Label] {
        &self.classes
    }

    /// The class of `label`, or `None` when the alphabet does not hold it.
    #[inline]
    pub fn class_of(&self, label: Label) -> Option<usize> {
        self.class_index.get(label.restrict(self.mask))
    }

    /// The successor of `q` on the label of class `class`.
    #[inline]
    pub fn next(&self, q: StateId, class: usize) -> StateId {
        self.delta[q * self.classes.len() + class] as usize
    }

    /// The successor of `q` on `label` (`None` when the label is not in the alphabet).
    pub fn step(&self, q: StateId, label: Label) -> Option<StateId> {
        self.class_of(label).map(|c| self.next(q, c))
    }

    /// The state of formula `f`, if `f` was met during extraction.
    pub fn state_of(&self, f: FormulaId) -> Option<StateId> {
        self.of_formula.get(&f).copied()
    }

    /// The automaton in Graphviz DOT; an edge lists its labels when there are few.
    pub fn to_dot(&self, vocab: &Vocab) -> String {
        let mut out = String::from("digraph automaton {\n  rankdir=LR;\n  node [shape=box];\n");
        let esc = |s: &str| s.replace('\\', "\\\\").replace('"', "\\\"");
        for (q, s) in self.states.iter().enumerate() {
            let shape = match q {
                Automaton::TRUE => ", shape=doublecircle",
                Automaton::FALSE => ", shape=circle",
                _ => "",
            };
            let _ = writeln!(out, "  q{q} [label=\"{q}: {}\"{shape}];", esc(&s.text));
        }
        for (t, &q) in self.tasks.iter().enumerate() {
            let _ = writeln!(
                out,
                "  task{t} [shape=plaintext, label=\"task {t}\"];\n  task{t} -> q{q};"
            );
        }
        let nc = self.classes.len();
        for q in 2..self.states.len() {
            let mut by_target: Vec<(usize, Vec<Label>)> = Vec::new();
            for c in 0..nc {
                let r = self.next(q, c);
                match by_target.iter_mut().find(|(t, _)| *t == r) {
                    Some((_, ls)) => ls.push(self.classes[c]),
                    None => by_target.push((r, vec![self.classes[c]])),
                }
            }
            for (r, ls) in by_target {
                let label = if ls.len() <= 4 {
                    ls.iter()
                        .map(|&l| vocab.format_label(l))
                        .collect::<Vec<_>>()
                        .join(" ; ")
                } else {
                    format!("{} labels", ls.len())
                };
                let _ = writeln!(out, "  q{q} -> q{r} [label=\"{}\"];", esc(&label));
            }
        }
        out.push_str("}\n");
        out
    }
}

/// The states of the transition table (`nc` columns) from which state 0 cannot be
/// reached; state 0 itself is live.
fn dead_states(table: &[u32], nc: usize) -> Vec<bool> {
    let n = table.len() / nc.max(1);
    let mut preds: Vec<Vec<u32>> = vec![Vec::new(); n];
    for q in 0..n {
        for &r in &table[q * nc..(q + 1) * nc] {
            preds[r as usize].push(q as u32);
        }
    }
    let mut live = vec![false; n];
    let mut stack = vec![0usize];
    live[0] = true;
    while let Some(r) = stack.pop() {
        for &q in &preds[r] {
            if !live[q as usize] {
                live[q as usize] = true;
                stack.push(q as usize);
            }
        }
    }
    live.iter().map(|&l| !l).collect()
}

#[cfg(test)]
mod tests {
    use super::super::{parse_formula, Names};
    use super::*;

    fn build(tasks: &[&str]) -> (Automaton, Store, Vocab) {
        let mut store = Store::new();
        let mut vocab = Vocab::new();
        let fs: Vec<_> = tasks
            .iter()
            .map(|t| parse_formula(t, &mut Names::Infer(&mut vocab), &mut store).unwrap())
            .collect();
        let a = Automaton::build(&mut store, &vocab, &fs, &Alphabet::AllLabels).unwrap();
        (a, store, vocab)
    }

    #[test]
    fn equivalent_formulas_are_one_state() {
        // F b | F(a & F b) is F b: the task and its progression merge.
        let (a, _, _) = build(&["F b | F (a & F b)", "F b"]);
        assert_eq!(a.tasks()[0], a.tasks()[1]);
        assert_eq!(a.num_subtasks(), 1);
        assert_eq!(a.states()[a.tasks()[0]].text, "F b");
    }

    #[test]
    fn a_sequence_of_n_has_n_subtasks() {
        let (a, _, _) = build(&["F (a & F (b & F c))"]);
        assert_eq!(a.num_subtasks(), 3);
        let (a, _, vocab) = build(&["F (a & F b)", "F (a & F c)"]);
        assert_eq!(a.num_subtasks(), 4);
        let q = a.tasks()[0];
        let qa = a.step(q, vocab.parse_label("a").unwrap()).unwrap();
        assert_eq!(a.states()[qa].text, "F b");
        assert_eq!(
            a.step(qa, vocab.parse_label("b").unwrap()),
            Some(Automaton::TRUE)
        );
    }

    #[test]
    fn under_ltlf_a_strong_next_waits_for_its_step() {
        use super::super::Semantics;
        // Co-safe: F (a & X true) is F a, done when a holds. LTLf: one step later.
        let (co, _, vocab) = build(&["F (a & X true)"]);
        assert_eq!(co.num_subtasks(), 1);
        let a = vocab.parse_label("a").unwrap();
        assert_eq!(co.step(co.tasks()[0], a), Some(Automaton::TRUE));
        let mut store = Store::with_semantics(Semantics::Ltlf);
        let mut vocab = Vocab::new();
        let fs: Vec<_> = ["F (a & X true)", "G !b & F a", "a U (b & WX false)"]
            .iter()
            .map(|t| parse_formula(t, &mut Names::Infer(&mut vocab), &mut store).unwrap())
            .collect();
        let lf = Automaton::build(&mut store, &vocab, &fs, &Alphabet::AllLabels).unwrap();
        let (a, b) = (
            vocab.parse_label("a").unwrap(),
            vocab.parse_label("b").unwrap(),
        );
        let q = lf.step(lf.tasks()[0], a).unwrap();
        assert_eq!(lf.states()[q].text, "WX false");
        assert_eq!(lf.step(q, Label::EMPTY), Some(Automaton::TRUE));
        // G !b & F a: satisfied on a, falsified on b, whatever else.
        assert_eq!(lf.step(lf.tasks()[1], a), Some(Automaton::TRUE));
        assert_eq!(lf.step(lf.tasks()[1], b), Some(Automaton::FALSE));
        assert_eq!(lf.step(lf.tasks()[1], Label::EMPTY), Some(lf.tasks()[1]));
        // a U (b & WX false): b ends it well, a keeps it going, else it fails.
        assert_eq!(lf.step(lf.tasks()[2], b), Some(Automaton::TRUE));
        assert_eq!(lf.step(lf.tasks()[2], a), Some(lf.tasks()[2]));
        assert_eq!(lf.step(lf.tasks()[2], Label::EMPTY), Some(Automaton::FALSE));
    }

    #[test]
    fn nested_until_progression_is_finite() {
        // Regression: without simplification in context, progressing this over {a}
        // nested `!b U !a | (F c & (!b U !a | (F c & ...)))` for ever.
        let (a, _, _) = build(&["F c U (!b U !a)"]);
        assert!(a.unmerged <= 4, "{}", a.unmerged);
        assert_eq!(a.num_subtasks(), 3);
    }

    #[test]
    fn too_many_formulas_is_an_error_not_a_hang() {
        // F(a & X^k b) remembers each of the last k+1 steps where a held: 2^(k+1)
        // sub-tasks, too many for k = 17.
        let k = 17;
        let mut text = "b".to_string();
        for _ in 0..k {
            text = format!("X {text}");
        }
        let mut store = Store::new();
        let mut vocab = Vocab::new();
        let f = parse_formula(
            &format!("F (a & {text})"),
            &mut Names::Infer(&mut vocab),
            &mut store,
        )
        .unwrap();
        let e = Automaton::build(&mut store, &vocab, &[f], &Alphabet::AllLabels).unwrap_err();
        assert!(matches!(e, AutomatonError::TooManyStates { .. }), "{e}");
    }

    #[test]
    fn too_many_props_to_enumerate_is_an_error() {
        let t: Vec<String> = (0..25).map(|i| format!("p{i}")).collect();
        let mut store = Store::new();
        let mut vocab = Vocab::new();
        let f = parse_formula(
            &format!("F ({})", t.join(" & ")),
            &mut Names::Infer(&mut vocab),
            &mut store,
        )
        .unwrap();
        let e = Automaton::build(&mut store, &vocab, &[f], &Alphabet::AllLabels).unwrap_err();
        assert_eq!(e, AutomatonError::TooManyProps(25));
        // Over a given alphabet it works.
        let a = Automaton::build(
            &mut store,
            &vocab,
            &[f],
            &Alphabet::Labels(vec![Label(0), vocab.all()]),
        )
        .unwrap();
        assert_eq!(a.num_subtasks(), 1);
    }
}
