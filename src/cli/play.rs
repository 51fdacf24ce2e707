//! `lpopl play`: walk the craft world from the terminal (w/a/s/d, q to quit).
//!
//! Input is read a line at a time and every character of a line is one move, so a
//! pipe can drive it: `echo ddds | lpopl play --map 0 --task 'F a'`.

use std::io::{BufRead, Write};

use anyhow::{bail, Context, Result};
use clap::Args;

use lpopl::env::craft::{vocab, CraftConfig, CraftMap, CraftWorld};
use lpopl::env::Env;
use lpopl::ltl::{parse_formula, Alphabet, Automaton, Names, Store, TaskSet};

#[derive(Args)]
pub struct PlayArgs {
    /// A map file, or `0`..`9` for the paper's maps.
    #[arg(long)]
    map: String,
    /// The task, a co-safe formula over the craft propositions.
    #[arg(long, conflicts_with = "tasks", required_unless_present = "tasks")]
    task: Option<String>,
    /// A task file or built-in set; pick the task with `--index`.
    #[arg(long, requires = "index")]
    tasks: Option<String>,
    /// The task's index in `--tasks` (from 0).
    #[arg(long)]
    index: Option<usize>,
    /// The slip probability.
    #[arg(long, default_value_t = 0.0)]
    slip: f64,
    /// The seed of the episode (matters only with slip).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

pub fn run(args: PlayArgs) -> Result<()> {
    let vocab = vocab();
    let (mut store, formula) = match (&args.task, &args.tasks) {
        (Some(text), _) => {
            let mut store = Store::new();
            let f = parse_formula(text, &mut Names::Known(&vocab), &mut store)?;
            (store, f)
        }
        (None, Some(spec)) => {
            let set = TaskSet::load(spec, Some(&vocab))
                .with_context(|| format!("cannot load tasks `{spec}`"))?;
            let i = args.index.unwrap_or(0);
            let Some(t) = set.tasks.get(i) else {
                bail!(
                    "task index {i} out of range: `{spec}` has {} tasks",
                    set.tasks.len()
                );
            };
            let f = t.formula;
            (set.store, f)
        }
        (None, None) => bail!("give --task FORMULA or --tasks SET --index I"),
    };
    let map =
        CraftMap::load(&args.map).with_context(|| format!("cannot load map `{}`", args.map))?;
    let config = CraftConfig {
        slip: args.slip,
        ..CraftConfig::for_tasks(store.props(formula))
    };
    let mut world = CraftWorld::new(map, config)?;
    let automaton = Automaton::build(
        &mut store,
        &vocab,
        &[formula],
        &Alphabet::Labels(world.labels()),
    )?;
    let label = world.reset(args.seed);
    let mut q = automaton
        .step(automaton.tasks()[0], label)
        .unwrap_or(Automaton::FALSE);
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    writeln!(out, "keys: w up, d right, s down, a left, q quit")?;
    draw(&mut out, &world)?;
    status(&mut out, &world, &automaton, &vocab, 0, q, 0.0)?;
    if finished(&mut out, q)? {
        return Ok(());
    }
    let mut steps = 0u32;
    for line in std::io::stdin().lock().lines() {
        let line = line.context("cannot read standard input")?;
        for ch in line.chars() {
            let action = match ch {
                'w' => 0,
                'd' => 1,
                's' => 2,
                'a' => 3,
                'q' => {
                    writeln!(out, "quit after {steps} steps")?;
                    return Ok(());
                }
                c if c.is_whitespace() => continue,
                c => {
                    writeln!(out, "unknown key {c:?} (w/a/s/d, q)")?;
                    continue;
                }
            };
            let step = world.step(&action);
            steps += 1;
            q = automaton.step(q, step.label).unwrap_or(Automaton::FALSE);
            let reward = if q == Automaton::TRUE { 1.0 } else { 0.0 };
            status(&mut out, &world, &automaton, &vocab, steps, q, reward)?;
            if Automaton::is_terminal(q) {
                draw(&mut out, &world)?;
                finished(&mut out, q)?;
                return Ok(());
            }
        }
        draw(&mut out, &world)?;
    }
    writeln!(out, "end of input after {steps} steps; task not finished")?;
    Ok(())
}

fn draw(out: &mut impl Write, world: &CraftWorld) -> Result<()> {
    let map = world.map();
    let pos = world.position();
    let text = map.to_string();
    for (r, line) in text.lines().enumerate() {
        let row: String = line
            .chars()
            .enumerate()
            .map(|(c, ch)| match ch {
                _ if (r, c) == pos => '@',
                'A' => ' ',
                ch => ch,
            })
            .collect();
        writeln!(out, "{row}")?;
    }
    Ok(())
}

fn status(
    out: &mut impl Write,
    world: &CraftWorld,
    automaton: &Automaton,
    vocab: &lpopl::ltl::Vocab,
    steps: u32,
    q: usize,
    reward: f64,
) -> Result<()> {
    let hour = world
        .hour()
        .map_or_else(String::new, |h| format!("  hour {h}"));
    writeln!(
        out,
        "step {steps}  at {:?}{hour}  label {}  task {}  reward {reward}",
        world.position(),
        vocab.format_label(world.label()),
        automaton.states()[q].text,
    )?;
    Ok(())
}

fn finished(out: &mut impl Write, q: usize) -> Result<bool> {
    match q {
        Automaton::TRUE => writeln!(out, "task satisfied")?,
        Automaton::FALSE => writeln!(out, "task falsified")?,
        _ => return Ok(false),
    }
    Ok(true)
}
