//! `lpopl ltl`: parse, progress, check, extract sub-tasks, and build or read the
//! limit-deterministic automaton of an infinite-trace formula.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use serde_json::json;

use lpopl::ltl::{
    lasso_satisfies, parse_formula, Alphabet, Automaton, FormulaId, Label, Lasso, Ldba, Names,
    Semantics, Store, TaskSet, TraceStatus, Vocab, SAT_BUDGET,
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
    /// Say whether a finite trace satisfies, falsifies or leaves pending a formula;
    /// with --semantics ltl, whether the lasso word `trace · loop^ω` satisfies or
    /// violates it.
    Check {
        /// The formula, in Spot's syntax.
        formula: String,
        /// Steps separated by `;`, each a comma-separated list of true propositions
        /// (a step may be empty: `a;;b`). With --semantics ltl, the prefix of the
        /// lasso (`''`: none).
        #[arg(long, allow_hyphen_values = true)]
        trace: String,
        /// With --semantics ltl (and only then): the steps that repeat for ever after
        /// the trace, written as the trace is (at least one step).
        #[arg(long = "loop", value_name = "STEPS", allow_hyphen_values = true)]
        cycle: Option<String>,
        #[command(flatten)]
        opts: FormulaOpts,
    },
    /// Print the limit-deterministic Büchi automaton of a formula read with
    /// --semantics ltl (or of an HOA file, with --from-hoa): a summary, its states
    /// and transitions, or the automaton in the HOA format (v1) with --hoa.
    Automaton {
        /// The formula, in Spot's syntax (not with --from-hoa).
        #[arg(required_unless_present = "from_hoa", conflicts_with = "from_hoa")]
        formula: Option<String>,
        /// Read the automaton from this HOA file instead (`-` for stdin); it must be
        /// a limit-deterministic Büchi automaton; with --props, over those
        /// propositions only.
        #[arg(long, value_name = "FILE")]
        from_hoa: Option<String>,
        /// Write the automaton in the HOA format (v1).
        #[arg(long)]
        hoa: bool,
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
        /// How the tasks are read: `cosafe` (the paper's) or `ltlf` (finite traces);
        /// `ltl` (infinite traces) has no automaton of sub-tasks.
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
    /// How the formula is read: `cosafe` (the paper's), `ltlf` (finite traces) or
    /// `ltl` (infinite traces).
    #[arg(long, value_enum, default_value_t = Semantics::Cosafe)]
    semantics: Semantics,
}

struct Parsed {
    vocab: Vocab,
    store: Store,
    formula: FormulaId,
}

impl FormulaOpts {
    /// The vocabulary of --props (empty without).
    fn vocab(&self) -> Result<Vocab> {
        Ok(match &self.props {
            Some(list) => Vocab::from_pairs(
                list.split(',')
                    .map(str::trim)
                    .filter(|s| !s.is_empty())
                    .map(|s| (s, None)),
            )
            .context("bad --props")?,
            None => Vocab::new(),
        })
    }

    fn parse(&self, text: &str) -> Result<Parsed> {
        let mut vocab = self.vocab()?;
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
            cycle,
            opts,
        } => match (opts.semantics, cycle) {
            (Semantics::Ltl, Some(cycle)) => check_lasso(&formula, &trace, &cycle, &opts),
            (Semantics::Ltl, None) => bail!(
                "--semantics ltl needs --loop: an infinite trace is the --trace followed by \
                 the --loop steps repeated for ever"
            ),
            (s, Some(_)) => bail!(
                "--loop is for --semantics ltl (infinite traces); under --semantics {s} a \
                 trace is finite"
            ),
            (_, None) => check(&formula, &trace, &opts),
        },
        LtlCommand::Automaton {
            formula,
            from_hoa,
            hoa,
            opts,
        } => automaton(formula.as_deref(), from_hoa.as_deref(), hoa, &opts),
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

/// The steps of a `--trace` or `--loop`: none for an empty text when `empty_is_none`
/// (a lasso's prefix), else one per `;`-separated part.
fn steps(
    opts: &FormulaOpts,
    vocab: &mut Vocab,
    text: &str,
    empty_is_none: bool,
) -> Result<Vec<Label>> {
    if empty_is_none && text.trim().is_empty() {
        return Ok(Vec::new());
    }
    text.split(';').map(|s| opts.label(vocab, s)).collect()
}

/// `lpopl ltl check --semantics ltl --loop`: whether the lasso word
/// `trace · loop^ω` satisfies the formula, by the direct semantics on its
/// positions.
fn check_lasso(formula: &str, trace: &str, cycle: &str, opts: &FormulaOpts) -> Result<()> {
    let mut p = opts.parse(formula)?;
    if cycle.trim().is_empty() {
        bail!(
            "--loop is empty: the loop of a lasso needs at least one step (`--loop ';'` is \
             two empty steps, `--loop a` one where a holds)"
        );
    }
    let prefix = steps(opts, &mut p.vocab, trace, true)?;
    let cycle = steps(opts, &mut p.vocab, cycle, false)?;
    let lasso = Lasso::new(prefix, cycle).expect("the loop has a step");
    let ast = lpopl::ltl::parse(formula)?;
    let status = if lasso_satisfies(&ast, &p.vocab, &lasso) {
        "satisfied"
    } else {
        "violated"
    };
    if opts.json {
        outln!("{}", json!({ "status": status }));
    } else {
        outln!("{status}");
    }
    Ok(())
}

/// `lpopl ltl automaton`: the limit-deterministic automaton of a formula (or read
/// from an HOA file), as a summary and its transitions, as JSON, or in HOA.
fn automaton(
    formula: Option<&str>,
    from_hoa: Option<&str>,
    hoa: bool,
    opts: &FormulaOpts,
) -> Result<()> {
    let (a, name) = match (formula, from_hoa) {
        (_, Some(path)) => {
            let text = if path == "-" {
                std::io::read_to_string(std::io::stdin()).context("cannot read stdin")?
            } else {
                std::fs::read_to_string(path).with_context(|| format!("cannot read {path}"))?
            };
            let known = opts.vocab()?;
            let a = Ldba::from_hoa(&text, opts.props.as_ref().map(|_| &known))
                .with_context(|| format!("{path} is not a limit-deterministic Büchi automaton"))?;
            (a, path.to_string())
        }
        (Some(f), None) => {
            if opts.semantics != Semantics::Ltl {
                bail!(
                    "`lpopl ltl automaton` builds the limit-deterministic automaton of a formula \
                     over infinite traces: add --semantics ltl (the automaton of co-safe and \
                     LTLf tasks is `lpopl ltl subtasks`)"
                );
            }
            let mut p = opts.parse(f)?;
            let a = Ldba::build(&mut p.store, &p.vocab, p.formula)?;
            (a, p.store.display(p.formula, &p.vocab).to_string())
        }
        (None, None) => unreachable!("clap requires a formula or --from-hoa"),
    };
    if hoa {
        out!("{}", a.to_hoa(&name));
        return Ok(());
    }
    let states = a.states().len();
    if opts.json {
        outln!(
            "{}",
            json!({
                "states": states,
                "accepting_part": a.num_accepting_part(),
                "transitions": a.num_transitions(),
                "initial": a.initial(),
                "props": a.props(),
                "acceptance": "transition-based Büchi",
            })
        );
        return Ok(());
    }
    outln!(
        "{states} states ({} in the accepting part), {} transitions, initial {:?}",
        a.num_accepting_part(),
        a.num_transitions(),
        a.initial()
    );
    for (q, s) in a.states().iter().enumerate() {
        let part = if s.accepting_part {
            "accepting"
        } else {
            "initial"
        };
        outln!("{q:>3} [{part}] {}", s.name);
        for l in 0..a.num_letters() {
            for e in a.successors(q, l) {
                let acc = if e.accepting { "  (accepting)" } else { "" };
                outln!("      {{{}}} -> {}{acc}", a.letter_names(l), e.to);
            }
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
