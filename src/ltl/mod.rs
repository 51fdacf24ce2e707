//! Co-safe LTL, LTLf and LTL over infinite traces: vocabulary, parser, co-safe
//! check, interning store, progression, the minimised automaton of sub-tasks, and
//! the limit-deterministic automaton of an infinite-trace formula.
//!
//! The pipeline: [`parse()`] turns text into a syntax tree with spans;
//! [`parse_formula`] checks that it is co-safe and builds the simplified formula in
//! a [`Store`] (`cosafe.rs`; or, in a store of [`Semantics::Ltlf`], `ltlf.rs` reads
//! it over finite traces); [`Store::progress`] is LTL progression; [`Automaton::build`]
//! extracts the sub-tasks of a task set and merges equivalent ones. Over infinite
//! traces ([`Semantics::Ltl`], `omega/`), [`lasso_satisfies`] decides a lasso word
//! `u · v^ω` directly and [`Ldba::build`] builds the limit-deterministic Büchi
//! automaton of a formula, written and read in the HOA format ([`Ldba::to_hoa`],
//! [`Ldba::from_hoa`]).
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

mod automaton;
mod cosafe;
mod error;
mod formula;
mod ltlf;
mod omega;
mod parse;
mod tasks;
mod vocab;

pub use automaton::{
    Alphabet, Automaton, AutomatonError, State, StateId, MAX_ENUMERATED_PROPS, MAX_FORMULAS,
    MAX_TRANSITIONS,
};
pub use cosafe::Names;
pub use error::{ErrorKind, LtlError};
pub use formula::{Display, FormulaId, Node, Semantics, Store, TraceStatus};
pub use omega::{
    lasso_satisfies, HoaError, Lasso, Ldba, LdbaEdge, LdbaError, LdbaState, NotCovered, TaskLdba,
    MAX_GUESSED, MAX_LDBA_PROPS, MAX_LDBA_STATES,
};
pub use parse::{parse, Ast, BinOp, Spanned, UnOp, MAX_DEPTH, MAX_PARENS};
pub use tasks::{Task, TaskError, TaskSet, BUILTIN};
pub use vocab::{is_valid_name, Label, Prop, Vocab, VocabError, MAX_PROPS};

/// The most progressions the satisfiability check of an LTLf formula may spend; past
/// it the formula is accepted unchecked (and a task no trace satisfies is then
/// falsified at once by its automaton).
pub const SAT_BUDGET: usize = 1 << 20;

/// Parses `input` and builds it in `store` under the store's semantics: co-safe (it
/// must be co-safe), LTLf (some finite trace must satisfy it) or LTL (any formula).
pub fn parse_formula(
    input: &str,
    names: &mut Names<'_>,
    store: &mut Store,
) -> Result<FormulaId, LtlError> {
    let ast = parse(input)?;
    match store.semantics() {
        Semantics::Cosafe => cosafe::to_store(&ast, input, names, store),
        Semantics::Ltlf => {
            let f = ltlf::to_store(&ast, input, names, store)?;
            if store.satisfiable_finite(f, SAT_BUDGET) == Some(false) {
                return Err(LtlError::new(
                    ErrorKind::Unsatisfiable,
                    input,
                    0..input.len(),
                ));
            }
            Ok(f)
        }
        Semantics::Ltl => ltlf::to_store(&ast, input, names, store),
    }
}
