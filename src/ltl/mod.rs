//! Co-safe LTL: vocabulary, parser, co-safe check, interning store, progression and
//! the minimised automaton of sub-tasks.
//!
//! The pipeline: [`parse()`] turns text into a syntax tree with spans;
//! [`cosafe::to_store`] checks that it is co-safe and builds the simplified formula in
//! a [`Store`]; [`Store::progress`] is LTL progression; [`Automaton::build`] extracts
//! the sub-tasks of a task set and merges equivalent ones.
//!
//! ```
//! use lpopl::ltl::{parse_formula, Alphabet, Automaton, Names, Store, Vocab};
//!
//! let mut vocab = Vocab::new();
//! let mut store = Store::new();
//! let task = parse_formula("F (a & F b)", &mut Names::Infer(&mut vocab), &mut store).unwrap();
//! let after_a = store.progress(task, vocab.parse_label("a").unwrap());
//! assert_eq!(store.display(after_a, &vocab).to_string(), "F b");
//! let automaton = Automaton::build(&mut store, &vocab, &[task], &Alphabet::AllLabels).unwrap();
//! assert_eq!(automaton.num_subtasks(), 2);
//! ```

pub mod automaton;
pub mod cosafe;
pub mod error;
pub mod formula;
pub mod parse;
pub mod tasks;
pub mod vocab;

pub use automaton::{Alphabet, Automaton, AutomatonError, StateId};
pub use cosafe::Names;
pub use error::{ErrorKind, LtlError};
pub use formula::{FormulaId, Node, Store};
pub use parse::parse;
pub use tasks::{TaskError, TaskSet};
pub use vocab::{Label, Prop, Vocab, VocabError};

/// Parses `input`, checks that it is co-safe and builds it in `store`.
pub fn parse_formula(
    input: &str,
    names: &mut Names<'_>,
    store: &mut Store,
) -> Result<FormulaId, LtlError> {
    let ast = parse(input)?;
    cosafe::to_store(&ast, input, names, store)
}
