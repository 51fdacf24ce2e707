//! Task sets: files of formulas, one per line, and the paper's built-in sets.
//!
//! A set is read under one [`Semantics`] (co-safe by default); its store has it.

use std::fmt;
use std::path::Path;

use thiserror::Error;

use super::{parse_formula, FormulaId, LtlError, Names, Semantics, Store, Vocab};

/// The built-in task sets, by name, with their file text.
pub const BUILTIN: &[(&str, &str)] = &[
    ("sequence", include_str!("../../tasks/sequence.ltl")),
    ("interleaving", include_str!("../../tasks/interleaving.ltl")),
    ("safety", include_str!("../../tasks/safety.ltl")),
    (
        "zones-sequence",
        include_str!("../../tasks/zones-sequence.ltl"),
    ),
    (
        "zones-interleaving",
        include_str!("../../tasks/zones-interleaving.ltl"),
    ),
    (
        "zones-avoidance",
        include_str!("../../tasks/zones-avoidance.ltl"),
    ),
    ("zones-train", include_str!("../../tasks/zones-train.ltl")),
    ("letter-train", include_str!("../../tasks/letter-train.ltl")),
    (
        "letter-train-pairs",
        include_str!("../../tasks/letter-train-pairs.ltl"),
    ),
    ("recurrence", include_str!("../../tasks/recurrence.ltl")),
];

/// The names of the built-in task sets, comma-separated.
fn builtin_names() -> String {
    let names: Vec<&str> = BUILTIN.iter().map(|(name, _)| *name).collect();
    names.join(", ")
}

/// One task of a set.
#[derive(Clone, Debug)]
pub struct Task {
    /// The formula as written in the file.
    pub source: String,
    /// The comment after it on its line, if any (the paper's task name).
    pub comment: Option<String>,
    /// The formula in the store.
    pub formula: FormulaId,
}

/// A set of tasks over one vocabulary, with the store that holds their formulas.
#[derive(Clone, Debug)]
pub struct TaskSet {
    /// The set's name: a built-in name, or the file's stem.
    pub name: String,
    /// The propositions.
    pub vocab: Vocab,
    /// The store of formulas.
    pub store: Store,
    /// The tasks, in file order.
    pub tasks: Vec<Task>,
}

/// An error in reading a task set.
#[derive(Debug, Error)]
pub enum TaskError {
    /// Neither a built-in set nor an existing file.
    #[error(
        "{spec}: no such file, and not a built-in task set (the built-in sets are {})",
        builtin_names()
    )]
    NotFound {
        /// The task set as given.
        spec: String,
    },
    /// The file exists but could not be read. The message leaves the cause to
    /// `source()`, so that a chain printed with `{:#}` says it once.
    #[error("cannot read task file {path}")]
    Io {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A formula in the file is wrong.
    #[error("{origin}:{line}: {error}")]
    Formula {
        /// The file or built-in set.
        origin: String,
        /// The 1-based line.
        line: usize,
        /// The error in the formula.
        error: LtlError,
    },
    /// The file holds no task.
    #[error("{0}: no tasks (every line is empty or a comment)")]
    Empty(String),
}

impl TaskSet {
    /// Reads a co-safe task set: `spec` is a built-in name (`sequence`,
    /// `interleaving`, `safety`; over the zones world's colours `zones-sequence`,
    /// `zones-interleaving`, `zones-avoidance`; over the letter world's letters
    /// `letter-train`; over the craft world's, read with [`Semantics::Ltl`],
    /// `recurrence`) or a path. With `vocab`, propositions must be known to it; without,
    /// the vocabulary is inferred from the formulas.
    pub fn load(spec: &str, vocab: Option<&Vocab>) -> Result<TaskSet, TaskError> {
        TaskSet::load_with(spec, vocab, Semantics::Cosafe)
    }

    /// [`TaskSet::load`] under `semantics`.
    pub fn load_with(
        spec: &str,
        vocab: Option<&Vocab>,
        semantics: Semantics,
    ) -> Result<TaskSet, TaskError> {
        if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == spec) {
            return TaskSet::parse_with(name, text, vocab, semantics);
        }
        let text = std::fs::read_to_string(spec).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                TaskError::NotFound {
                    spec: spec.to_string(),
                }
            } else {
                TaskError::Io {
                    path: spec.to_string(),
                    source,
                }
            }
        })?;
        let name = Path::new(spec)
            .file_stem()
            .map_or_else(|| spec.to_string(), |s| s.to_string_lossy().into_owned());
        TaskSet::parse_with(&name, &text, vocab, semantics).map_err(|e| match e {
            TaskError::Formula { line, error, .. } => TaskError::Formula {
                origin: spec.to_string(),
                line,
                error,
            },
            TaskError::Empty(_) => TaskError::Empty(spec.to_string()),
            e => e,
        })
    }

    /// Parses the text of a task file (co-safe).
    pub fn parse(name: &str, text: &str, vocab: Option<&Vocab>) -> Result<TaskSet, TaskError> {
        TaskSet::parse_with(name, text, vocab, Semantics::Cosafe)
    }

    /// Parses the text of a task file under `semantics`.
    pub fn parse_with(
        name: &str,
        text: &str,
        vocab: Option<&Vocab>,
        semantics: Semantics,
    ) -> Result<TaskSet, TaskError> {
        let mut inferred = vocab.cloned().unwrap_or_default();
        let mut store = Store::with_semantics(semantics);
        let mut tasks = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let (formula_text, comment) = match line.split_once('#') {
                Some((f, c)) => (f, Some(c.trim().to_string()).filter(|c| !c.is_empty())),
                None => (line, None),
            };
            if formula_text.trim().is_empty() {
                continue;
            }
            let mut names = match vocab {
                Some(v) => Names::Known(v),
                None => Names::Infer(&mut inferred),
            };
            let formula = parse_formula(formula_text, &mut names, &mut store).map_err(|error| {
                TaskError::Formula {
                    origin: name.to_string(),
                    line: i + 1,
                    error,
                }
            })?;
            tasks.push(Task {
                source: formula_text.trim().to_string(),
                comment,
                formula,
            });
        }
        if tasks.is_empty() {
            return Err(TaskError::Empty(name.to_string()));
        }
        Ok(TaskSet {
            name: name.to_string(),
            vocab: inferred,
            store,
            tasks,
        })
    }

    /// The formulas, in task order.
    pub fn formulas(&self) -> Vec<FormulaId> {
        self.tasks.iter().map(|t| t.formula).collect()
    }

    /// A short name for task `i`: its comment's first word (up to a space, `:` or
    /// `,`, so that it is one field of `curve.csv`), else `task<i>`.
    pub fn task_name(&self, i: usize) -> String {
        self.tasks[i]
            .comment
            .as_deref()
            .and_then(|c| {
                c.split(|ch: char| ch == ':' || ch == ',' || ch.is_whitespace())
                    .next()
            })
            .filter(|w| !w.is_empty())
            .map_or_else(|| format!("task{i}"), str::to_string)
    }
}

impl fmt::Display for TaskSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for t in &self.tasks {
            writeln!(f, "{}", self.store.display(t.formula, &self.vocab))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Alphabet, Automaton, Node};
    use super::*;

    /// The safety rewrite of the paper's safety experiment (every `F φ` made safe at
    /// night), applied to a formula in the store.
    fn safety(store: &mut Store, vocab: &Vocab, f: FormulaId) -> FormulaId {
        match store.node(f).clone() {
            Node::Until(Store::TRUE, phi) => {
                let inner = safety(store, vocab, phi);
                let night = store.not_prop(vocab.lookup("is_night").unwrap());
                let shelter = store.prop(vocab.lookup("at_shelter").unwrap());
                let c = store.or2(night, shelter);
                let body = store.and2(inner, c);
                store.until(c, body)
            }
            Node::And(xs) => {
                let ys = xs.iter().map(|&x| safety(store, vocab, x)).collect();
                store.and(ys)
            }
            _ => f,
        }
    }

    #[test]
    fn safety_file_is_the_interleaving_file_rewritten() {
        let mut safe = TaskSet::load("safety", None).unwrap();
        let inter = TaskSet::load("interleaving", Some(&safe.vocab)).unwrap();
        assert_eq!(inter.tasks.len(), 10);
        for (i, t) in inter.tasks.iter().enumerate() {
            let mut names = Names::Known(&safe.vocab);
            let f = parse_formula(&t.source, &mut names, &mut safe.store).unwrap();
            let vocab = safe.vocab.clone();
            let rewritten = safety(&mut safe.store, &vocab, f);
            assert_eq!(rewritten, safe.tasks[i].formula, "task {i}");
        }
    }

    #[test]
    fn interleaving_starts_with_the_first_four_sequences() {
        let s = TaskSet::load("sequence", None).unwrap();
        let i = TaskSet::load("interleaving", Some(&s.vocab)).unwrap();
        for k in 0..4 {
            assert_eq!(s.tasks[k].source, i.tasks[k].source);
        }
        assert_eq!(s.task_name(9), "gem");
    }

    #[test]
    fn builtin_sets_have_the_expected_subtask_counts() {
        for (name, want) in [("sequence", 27), ("interleaving", 34), ("safety", 34)] {
            let mut t = TaskSet::load(name, None).unwrap();
            let fs = t.formulas();
            let a = Automaton::build(&mut t.store, &t.vocab, &fs, &Alphabet::AllLabels).unwrap();
            assert_eq!(a.num_subtasks(), want, "{name}");
        }
    }

    fn automaton(set: &mut TaskSet) -> Automaton {
        let fs = set.formulas();
        Automaton::build(&mut set.store, &set.vocab, &fs, &Alphabet::AllLabels).unwrap()
    }

    /// Whether `a` and `b` (over the same classes) are the same automaton up to the
    /// numbering of their sub-tasks, pairing the states reached from the tasks.
    fn isomorphic(a: &Automaton, b: &Automaton) -> bool {
        if a.classes() != b.classes() || a.num_states() != b.num_states() {
            return false;
        }
        let mut pair: std::collections::HashMap<usize, usize> = [
            (Automaton::TRUE, Automaton::TRUE),
            (Automaton::FALSE, Automaton::FALSE),
        ]
        .into();
        let mut stack: Vec<(usize, usize)> = a
            .tasks()
            .iter()
            .copied()
            .zip(b.tasks().iter().copied())
            .collect();
        while let Some((p, q)) = stack.pop() {
            match pair.get(&p) {
                Some(&r) if r == q => continue,
                Some(_) => return false,
                None => {}
            }
            pair.insert(p, q);
            for c in 0..a.classes().len() {
                stack.push((a.next(p, c), b.next(q, c)));
            }
        }
        true
    }

    #[test]
    fn the_paper_sets_give_the_same_automata_under_ltlf() {
        for name in ["sequence", "interleaving", "safety"] {
            let mut co = TaskSet::load(name, None).unwrap();
            let mut lf = TaskSet::load_with(name, None, Semantics::Ltlf).unwrap();
            let (a, b) = (automaton(&mut co), automaton(&mut lf));
            assert_eq!(a.tasks(), b.tasks(), "{name}");
            assert_eq!(a.classes(), b.classes(), "{name}");
            let texts = |x: &Automaton| {
                x.states()
                    .iter()
                    .map(|s| s.text.clone())
                    .collect::<Vec<_>>()
            };
            assert_eq!(texts(&a), texts(&b), "{name}");
            for q in 0..a.num_states() {
                for c in 0..a.classes().len() {
                    assert_eq!(a.next(q, c), b.next(q, c), "{name}: state {q}, class {c}");
                }
            }
        }
    }

    #[test]
    fn the_ltlf_safety_set_has_the_automaton_of_the_cosafe_one() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tasks/safety-ltlf.ltl");
        let mut co = TaskSet::load("safety", None).unwrap();
        let mut lf = TaskSet::load_with(path, Some(&co.vocab), Semantics::Ltlf).unwrap();
        assert_eq!(lf.tasks.len(), 10);
        let (a, b) = (automaton(&mut co), automaton(&mut lf));
        assert_eq!(b.num_subtasks(), 34);
        assert!(isomorphic(&a, &b));
        // It is not co-safe, and the error says what to do.
        let e = TaskSet::load(path, None).unwrap_err().to_string();
        assert!(e.contains("or use --semantics ltlf"), "{e}");
    }

    #[test]
    fn the_recurrence_set_is_read_over_infinite_traces_only() {
        let mut set = TaskSet::load_with("recurrence", None, Semantics::Ltl).unwrap();
        assert_eq!(set.tasks.len(), 10);
        let vocab = set.vocab.clone();
        for (i, f) in set.formulas().into_iter().enumerate() {
            let ldba = crate::ltl::Ldba::build(&mut set.store, &vocab, f).unwrap();
            assert!(ldba.num_accepting_part() > 0, "task {i}");
        }
        let e = TaskSet::load("recurrence", None).unwrap_err().to_string();
        assert!(e.contains("not co-safe"), "{e}");
    }

    #[test]
    fn errors_name_the_line() {
        let e = TaskSet::parse("t", "# c\nF a\nG b\n", None).unwrap_err();
        assert!(
            e.to_string().starts_with("t:3: formula is not co-safe"),
            "{e}"
        );
        assert!(matches!(
            TaskSet::parse("t", "# only\n\n", None),
            Err(TaskError::Empty(_))
        ));
        let e = TaskSet::load("/no/such/file.ltl", None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/no/such/file.ltl: no such file, and not a built-in task set \
             (the built-in sets are sequence, interleaving, safety, zones-sequence, \
             zones-interleaving, zones-avoidance, zones-train, letter-train, letter-train-pairs, recurrence)"
        );
        let e = TaskSet::load(std::env::temp_dir().to_str().unwrap(), None).unwrap_err();
        assert!(e.to_string().starts_with("cannot read task file "), "{e}");
        let cause = std::error::Error::source(&e).unwrap().to_string();
        assert!(!e.to_string().contains(&cause), "{e}");
    }
}
