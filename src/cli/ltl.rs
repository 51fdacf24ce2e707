//! `lpopl ltl`: parse, progress, check and extract sub-tasks.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use serde_json::json;

use lpopl::ltl::{
    parse_formula, Alphabet, Automaton, FormulaId, Label, Names, Semantics, Store, TaskSet,
    TraceStatus, Vocab, SAT_BUDGET,
};

#[derive(Subcommand)]
pub enum LtlCommand {
    /// Print the simplified formula.
    Parse {
        /// The formula, in Spot's syntax.
        formula: String,
        #[command(flatten)]
        opts: FormulaOpts,
    },
    /// Print prog(label, formula).
    Progress {
        /// The formula, in Spot's syntax.
        formula: String,
        /// The true propositions, comma-separated (empty for none).
        #[arg(long, default_value = "", allow_hyphen_values = true)]
        label: String,
        #[command(flatten)]
        opts: FormulaOpts,
    },
    /// Say whether a finite trace satisfies, falsifies or leaves pending a formula.
    Check {
        /// The formula, in Spot's syntax.
        formula: String,
        /// Steps separated by `;`, each a comma-separated list of true propositions
        /// (a step may be empty: `a;;b`).
        #[arg(long)]
        trace: String,
        #[command(flatten)]
        opts: FormulaOpts,
    },
    /// Extract the sub-tasks of a task set (a file or `sequence`, `interleaving`,
    /// `safety`) and print them with their ids.
    Subtasks {
        /// A task file, or the name of a built-in set.
        tasks: String,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Write the automaton in Graphviz DOT to this file (`-` for stdout).
        #[arg(long, value_name = "FILE")]
        dot: Option<String>,
        /// How the tasks are read: `cosafe` (the paper's) or `ltlf` (finite traces).
        #[arg(long, value_enum, default_value_t = Semantics::Cosafe)]
        semantics: Semantics,
    },
}

#[derive(Args)]
pub struct FormulaOpts {
    /// The propositions, comma-separated; any other name is an error. Without it,
    /// the vocabulary is inferred from the formula.
    #[arg(long, value_name = "NAMES")]
    props: Option<String>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// How the formula is read: `cosafe` (the paper's) or `ltlf` (finite traces).
    #[arg(long, value_enum, default_value_t = Semantics::Cosafe)]
    semantics: Semantics,
}

struct Parsed {
    vocab: Vocab,
    store: Store,
    formula: FormulaId,
}

impl FormulaOpts {
    fn parse(&self, text: &str) -> Result<Parsed> {
        let mut vocab = match &self.props {
            Some(list) => Vocab::from_pairs(
                list.split(',')
                    .map(str::trim)
                    .filter(|s| !s.is_empty())
                    .map(|s| (s, None)),
            )
            .context("bad --props")?,
            None => Vocab::new(),
        };
        let mut store = Store::with_semantics(self.semantics);
        let formula = if self.props.is_some() {
            parse_formula(text, &mut Names::Known(&vocab), &mut store)?
        } else {
            parse_formula(text, &mut Names::Infer(&mut vocab), &mut store)?
        };
        Ok(Parsed {
            vocab,
            store,
            formula,
        })
    }

    /// Reads a label; with an inferred vocabulary, new names are added (they are
    /// irrelevant to the formula).
    fn label(&self, vocab: &mut Vocab, text: &str) -> Result<Label> {
        let mut label = Label::EMPTY;
        for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let p = match (vocab.lookup(name), &self.props) {
                (Some(p), _) => p,
                (None, None) => vocab
                    .add(name, None)
                    .with_context(|| format!("bad proposition `{name}`"))?,
                (None, Some(_)) => vocab.get(name)?,
            };
            label = label.with(p);
        }
        Ok(label)
    }
}

pub fn run(cmd: LtlCommand) -> Result<()> {
    match cmd {
        LtlCommand::Parse { formula, opts } => parse(&formula, &opts),
        LtlCommand::Progress {
            formula,
            label,
            opts,
        } => progress(&formula, &label, &opts),
        LtlCommand::Check {
            formula,
            trace,
            opts,
        } => check(&formula, &trace, &opts),
        LtlCommand::Subtasks {
            tasks,
            json,
            dot,
            semantics,
        } => subtasks(&tasks, json, dot, semantics),
    }
}

/// `lpopl ltl parse`: the simplified formula (and its propositions in JSON).
fn parse(formula: &str, opts: &FormulaOpts) -> Result<()> {
    let p = opts.parse(formula)?;
    let text = p.store.display(p.formula, &p.vocab).to_string();
    if opts.json {
        let props: Vec<&str> = p
            .store
            .props(p.formula)
            .props()
            .map(|q| p.vocab.name(q))
            .collect();
        outln!("{}", json!({ "formula": text, "props": props }));
    } else {
        outln!("{text}");
    }
    Ok(())
}

/// `lpopl ltl progress`: the formula progressed over one label.
fn progress(formula: &str, label: &str, opts: &FormulaOpts) -> Result<()> {
    let mut p = opts.parse(formula)?;
    let l = opts.label(&mut p.vocab, label)?;
    let g = p.store.progress(p.formula, l);
    let text = p.store.display(g, &p.vocab).to_string();
    if opts.json {
        outln!(
            "{}",
            json!({
                "formula": p.store.display(p.formula, &p.vocab).to_string(),
                "label": l.props().map(|q| p.vocab.name(q)).collect::<Vec<_>>(),
                "progressed": text,
            })
        );
    } else {
        outln!("{text}");
    }
    Ok(())
}

/// `lpopl ltl check`: whether a finite trace satisfies, falsifies or leaves the
/// formula pending.
fn check(formula: &str, trace: &str, opts: &FormulaOpts) -> Result<()> {
    let mut p = opts.parse(formula)?;
    let labels = trace
        .split(';')
        .map(|s| opts.label(&mut p.vocab, s))
        .collect::<Result<Vec<_>>>()?;
    let result = p.store.check_trace(p.formula, &labels, SAT_BUDGET);
    let (status, step) = (result.name(), result.step());
    let g = match result {
        TraceStatus::Satisfied(_) => Store::TRUE,
        TraceStatus::Falsified(_) => Store::FALSE,
        TraceStatus::Pending(g) => g,
    };
    let text = p.store.display(g, &p.vocab).to_string();
    if opts.json {
        outln!(
            "{}",
            json!({ "status": status, "step": step, "formula": text })
        );
    } else {
        match step {
            Some(s) => outln!("{status} at step {s}"),
            None => outln!("pending: {text}"),
        }
    }
    Ok(())
}

/// `lpopl ltl subtasks`: the automaton of a task set, as text, JSON or DOT.
fn subtasks(tasks: &str, json: bool, dot: Option<String>, semantics: Semantics) -> Result<()> {
    let mut set = TaskSet::load_with(tasks, None, semantics)
        .with_context(|| format!("cannot load tasks `{tasks}`"))?;
    let started = std::time::Instant::now();
    let fs = set.formulas();
    let a = Automaton::build(&mut set.store, &set.vocab, &fs, &Alphabet::AllLabels)?;
    let seconds = started.elapsed().as_secs_f64();
    if let Some(path) = dot {
        let text = a.to_dot(&set.vocab);
        if path == "-" {
            out!("{text}");
            return Ok(());
        }
        std::fs::write(&path, text).with_context(|| format!("cannot write {path}"))?;
    }
    if json {
        let subtasks: Vec<_> = a
            .subtasks()
            .map(|q| json!({ "id": q, "formula": a.states()[q].text }))
            .collect();
        outln!(
            "{}",
            json!({
                "count": a.num_subtasks(),
                "unmerged": a.unmerged,
                "tasks": a.tasks(),
                "subtasks": subtasks,
                "labels": a.classes().len(),
            })
        );
    } else {
        for q in a.subtasks() {
            outln!("{q:>3}  {}", a.states()[q].text);
        }
        outln!(
            "{} sub-tasks ({} formulas before merging)",
            a.num_subtasks(),
            a.unmerged
        );
        eprintln!(
            "extracted over {} labels in {:.1} ms",
            a.classes().len(),
            seconds * 1e3
        );
    }
    Ok(())
}
