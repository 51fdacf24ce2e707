//! The limit-deterministic automata of a task set as one automaton of sub-tasks
//! over an environment's labels.
//!
//! Every task's [`Ldba`] is built, its letters read as the environment's label
//! classes (a label restricted to the tasks' propositions), and the states of all
//! tasks put side by side; then states that behave alike on every class (the same
//! acceptance, letter by letter, into states that behave alike) are merged, as
//! [`Ldba::build`] merges the states of one automaton. A state equal across tasks
//! (same formula, same guess) is then one state: one sub-task, learned once.

use std::collections::HashMap;

use thiserror::Error;

use super::{Ldba, LdbaEdge, LdbaError};
use crate::ltl::{FormulaId, Label, Prop, Store, Vocab};

/// The sub-task automaton of tasks over infinite traces (see the module).
#[derive(Clone, Debug)]
pub struct TaskLdba {
    names: Vec<String>,
    accepting_part: Vec<bool>,
    tasks: Vec<Vec<usize>>,
    mask: Label,
    classes: Vec<Label>,
    class_of: HashMap<Label, usize>,
    /// `delta[q][class]`: the transitions of `q` on the class, sorted.
    delta: Vec<Vec<Vec<LdbaEdge>>>,
}

impl TaskLdba {
    /// The automaton of the tasks `formulas` (of a store of
    /// [`Semantics::Ltl`](crate::ltl::Semantics::Ltl)) over `labels`, the labels
    /// the environment can show.
    ///
    /// # Errors
    /// Those of [`Ldba::build`].
    pub fn build(
        store: &mut Store,
        vocab: &Vocab,
        formulas: &[FormulaId],
        labels: &[Label],
    ) -> Result<TaskLdba, LdbaError> {
        let ldbas = build_all(store, vocab, formulas)?;
        Ok(TaskLdba::merged(&ldbas, vocab, labels))
    }

    /// Like [`TaskLdba::build`], without merging: every task keeps its own states
    /// (the product of each task, as DQN-L learns it).
    ///
    /// # Errors
    /// Those of [`Ldba::build`].
    pub fn side_by_side(
        store: &mut Store,
        vocab: &Vocab,
        formulas: &[FormulaId],
        labels: &[Label],
    ) -> Result<TaskLdba, LdbaError> {
        let ldbas = build_all(store, vocab, formulas)?;
        Ok(TaskLdba::apart(&ldbas, vocab, labels))
    }

    /// The automaton of tasks given as automata (one task each, their
    /// propositions names of `vocab`: those of no proposition of `vocab` never
    /// hold), states that behave alike merged, as [`TaskLdba::build`] does.
    pub fn merged(ldbas: &[Ldba], vocab: &Vocab, labels: &[Label]) -> TaskLdba {
        let mut t = TaskLdba::apart(ldbas, vocab, labels);
        t.merge();
        t
    }

    /// Like [`TaskLdba::merged`], without merging (as [`TaskLdba::side_by_side`]).
    pub fn apart(ldbas: &[Ldba], vocab: &Vocab, labels: &[Label]) -> TaskLdba {
        let mask = ldbas.iter().fold(Label::EMPTY, |m, a| {
            a.props()
                .iter()
                .filter_map(|p| vocab.lookup(p))
                .fold(m, |m, p| m.with(p))
        });
        let mut classes: Vec<Label> = labels.iter().map(|l| l.restrict(mask)).collect();
        classes.sort_unstable();
        classes.dedup();
        let mut t = TaskLdba {
            names: Vec::new(),
            accepting_part: Vec::new(),
            tasks: Vec::new(),
            mask,
            class_of: classes.iter().enumerate().map(|(i, &c)| (c, i)).collect(),
            classes,
            delta: Vec::new(),
        };
        for ldba in ldbas {
            let base = t.names.len();
            t.tasks
                .push(ldba.initial().iter().map(|&q| base + q).collect());
            t.delta.extend(t.rows(ldba, vocab, base));
            for s in ldba.states() {
                t.names.push(s.name.clone());
                t.accepting_part.push(s.accepting_part);
            }
        }
        t
    }

    /// The transitions of every state of `ldba` on each class, its states numbered
    /// from `base`.
    fn rows(&self, ldba: &Ldba, vocab: &Vocab, base: usize) -> Vec<Vec<Vec<LdbaEdge>>> {
        let props: Vec<Option<Prop>> = ldba.props().iter().map(|p| vocab.lookup(p)).collect();
        let letter = |l: Label| {
            props
                .iter()
                .enumerate()
                .filter(|(_, p)| p.is_some_and(|p| l.contains(p)))
                .fold(0usize, |acc, (i, _)| acc | 1 << i)
        };
        (0..ldba.states().len())
            .map(|q| {
                self.classes
                    .iter()
                    .map(|&c| {
                        let es = ldba.successors(q, letter(c)).iter();
                        es.map(|e| LdbaEdge {
                            to: base + e.to,
                            accepting: e.accepting,
                        })
                        .collect()
                    })
                    .collect()
            })
            .collect()
    }

    /// The states of this automaton that the task `ldba` starts in, each of its
    /// initial states matched with one that behaves alike on every class (the
    /// same acceptance, letter by letter, into states that behave alike: the same
    /// language over the environment's labels), so that a policy over these states
    /// runs it as it is. `ldba` is read over this automaton's classes: a
    /// proposition of none of its tasks is not told apart, and refused.
    ///
    /// # Errors
    /// [`NotCovered`]: a proposition of `ldba` that none of the tasks reads, or an
    /// initial state that behaves as no state here.
    pub fn cover(&self, ldba: &Ldba, vocab: &Vocab) -> Result<Vec<usize>, NotCovered> {
        for p in ldba.props() {
            if !vocab.lookup(p).is_some_and(|p| self.mask.contains(p)) {
                return Err(NotCovered::Prop(p.clone()));
            }
        }
        let n = self.num_states();
        let mut delta = self.delta.clone();
        delta.extend(self.rows(ldba, vocab, n));
        let (class, _) = super::bisimilar_classes(&delta);
        ldba.initial()
            .iter()
            .map(|&q| {
                (0..n)
                    .find(|&r| class[r] == class[n + q])
                    .ok_or_else(|| NotCovered::State(ldba.states()[q].name.clone()))
            })
            .collect()
    }

    /// The automaton with `tasks` (the initial states of each, states of this
    /// automaton, as [`TaskLdba::cover`] finds them) instead of its own.
    pub fn with_tasks(mut self, tasks: Vec<Vec<usize>>) -> TaskLdba {
        self.tasks = tasks;
        self
    }

    /// The number of states (sub-tasks).
    pub fn num_states(&self) -> usize {
        self.names.len()
    }

    /// The name of state `q`: its formula, or its obligations.
    pub fn name(&self, q: usize) -> &str {
        &self.names[q]
    }

    /// Whether `q` is in the accepting part of its automaton.
    pub fn in_accepting_part(&self, q: usize) -> bool {
        self.accepting_part[q]
    }

    /// The initial states of each task.
    pub fn tasks(&self) -> &[Vec<usize>] {
        &self.tasks
    }

    /// The label classes (labels restricted to the tasks' propositions).
    pub fn classes(&self) -> &[Label] {
        &self.classes
    }

    /// The class of `label`, if the environment's labels hold it.
    pub fn class_of(&self, label: Label) -> Option<usize> {
        self.class_of.get(&label.restrict(self.mask)).copied()
    }

    /// The transitions of `q` on class `class` (none: the task is lost).
    pub fn successors(&self, q: usize, class: usize) -> &[LdbaEdge] {
        &self.delta[q][class]
    }

    /// Merges the states that behave alike (signature refinement, as
    /// [`Ldba::build`] merges), keeping each class's first state.
    fn merge(&mut self) {
        let (class, order) = super::bisimilar_classes(&self.delta);
        let new = |q: usize| class[q];
        self.delta = order
            .iter()
            .map(|&q| {
                self.delta[q]
                    .iter()
                    .map(|es| {
                        let mut v: Vec<LdbaEdge> = es
                            .iter()
                            .map(|e| LdbaEdge {
                                to: new(e.to),
                                accepting: e.accepting,
                            })
                            .collect();
                        v.sort_unstable();
                        v.dedup();
                        v
                    })
                    .collect()
            })
            .collect();
        self.names = order.iter().map(|&q| self.names[q].clone()).collect();
        self.accepting_part = order.iter().map(|&q| self.accepting_part[q]).collect();
        for t in &mut self.tasks {
            for q in t.iter_mut() {
                *q = new(*q);
            }
            t.sort_unstable();
            t.dedup();
        }
    }
}

/// Why a task's automaton is not run over a [`TaskLdba`] ([`TaskLdba::cover`]).
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum NotCovered {
    /// A proposition that none of the tasks reads.
    #[error("it reads `{0}`, which none of the tasks does")]
    Prop(String),
    /// An initial state that behaves as none of the states.
    #[error("its initial state `{0}` behaves as none of the sub-tasks")]
    State(String),
}

/// The automaton of each formula.
fn build_all(
    store: &mut Store,
    vocab: &Vocab,
    formulas: &[FormulaId],
) -> Result<Vec<Ldba>, LdbaError> {
    formulas
        .iter()
        .map(|&f| Ldba::build(store, vocab, f))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ltl::{parse_formula, Names, Semantics};

    fn build(tasks: &[&str], labels: &[&str]) -> (TaskLdba, Vocab) {
        let mut vocab = Vocab::new();
        for name in ["a", "b"] {
            vocab.add(name, None).unwrap();
        }
        let mut store = Store::with_semantics(Semantics::Ltl);
        let fs: Vec<FormulaId> = tasks
            .iter()
            .map(|t| parse_formula(t, &mut Names::Infer(&mut vocab), &mut store).unwrap())
            .collect();
        let ls: Vec<Label> = labels
            .iter()
            .map(|l| match *l {
                "" => Label::EMPTY,
                l => vocab.parse_label(l).unwrap(),
            })
            .collect();
        (
            TaskLdba::build(&mut store, &vocab, &fs, &ls).unwrap(),
            vocab,
        )
    }

    #[test]
    fn equal_states_across_tasks_are_one_sub_task() {
        let (alone, _) = build(&["GF a & GF b"], &["", "a", "b"]);
        let (both, v) = build(&["GF a & GF b", "GF b & GF a", "FG a"], &["", "a", "b"]);
        let mut vocab = v.clone();
        let mut store = Store::with_semantics(Semantics::Ltl);
        let fs: Vec<FormulaId> = ["GF a & GF b", "GF b & GF a"]
            .iter()
            .map(|t| parse_formula(t, &mut Names::Infer(&mut vocab), &mut store).unwrap())
            .collect();
        let apart = TaskLdba::side_by_side(&mut store, &vocab, &fs, &[Label::EMPTY]).unwrap();
        assert_eq!(apart.num_states(), 2 * alone.num_states());
        // The second task is the first (the same formula): no state of its own.
        assert_eq!(both.tasks()[0], both.tasks()[1]);
        let fg = build(&["FG a"], &["", "a", "b"]).0.num_states();
        assert_eq!(both.num_states(), alone.num_states() + fg);
        // `b` alone is a class; `a` with `b` is not a label of the world.
        let b = both.class_of(v.parse_label("b").unwrap()).unwrap();
        assert_eq!(both.classes()[b], v.parse_label("b").unwrap());
        assert_eq!(both.class_of(v.parse_label("a,b").unwrap()), None);
        // FG a loses nothing by waiting, and its accepting part dies on `b`.
        let q = both.tasks()[2][0];
        assert!(!both.in_accepting_part(q));
        let jumps = both.successors(q, both.class_of(v.parse_label("a").unwrap()).unwrap());
        assert_eq!(jumps.len(), 2);
        let acc = jumps.iter().find(|e| e.to != q).unwrap().to;
        assert!(both.successors(acc, b).is_empty());
    }

    #[test]
    fn an_automaton_that_behaves_as_a_task_is_covered() {
        let (t, v) = build(&["GF a & GF b", "FG a"], &["", "a", "b"]);
        let mut store = Store::with_semantics(Semantics::Ltl);
        let mut vocab = v.clone();
        let mut ldba = |f: &str| {
            let f = parse_formula(f, &mut Names::Infer(&mut vocab), &mut store).unwrap();
            Ldba::build(&mut store, &v, f).unwrap()
        };
        // The same formula, and a later state of the first task's: covered.
        assert_eq!(t.cover(&ldba("GF a & GF b"), &v), Ok(t.tasks()[0].clone()));
        assert_eq!(t.cover(&ldba("FG a"), &v), Ok(t.tasks()[1].clone()));
        // `GF a` alone is no state of either.
        assert!(matches!(
            t.cover(&ldba("GF a"), &v),
            Err(NotCovered::State(_))
        ));
        let (only_a, _) = build(&["GF a"], &["", "a", "b"]);
        assert_eq!(
            only_a.cover(&ldba("GF b"), &v),
            Err(NotCovered::Prop("b".into()))
        );
        let moved = t.clone().with_tasks(vec![t.tasks()[1].clone()]);
        assert_eq!(moved.tasks(), &t.tasks()[1..]);
    }
}
