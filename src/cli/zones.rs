//! `lpopl zones`: the zones world's layouts, and the reference of each task that
//! its test scores are divided by.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use serde_json::json;

use lpopl::env::zones::optimum::bounds;
use lpopl::env::zones::reference::value_of;
use lpopl::env::zones::{draw, vocab, Layout};
use lpopl::ltl::{Alphabet, Automaton, TaskSet};

#[derive(Subcommand)]
pub enum ZonesCommand {
    /// Draw a layout as text (`r`, `g`, `b`, `y` the zones, `A` the start) and
    /// print it in the layout file format.
    Show(ShowArgs),
    /// The reference of every task of a set on a layout: the zones in the order
    /// visited, the path's length, its steps T and γ^(T−1); and the steps and
    /// value of the best of a few simple controllers driving that path on the
    /// world's dynamics, which the optimum cannot be worse than.
    Reference(ReferenceArgs),
}

#[derive(Args)]
pub struct ShowArgs {
    /// `0`..`3`, `random:SEED`, `field:SEED` or a layout file.
    layout: String,
}

#[derive(Args)]
pub struct ReferenceArgs {
    /// A task file, or `zones-sequence`, `zones-interleaving`, `zones-avoidance`.
    #[arg(long)]
    tasks: String,
    /// `0`..`3`, `random:SEED`, `field:SEED` or a layout file.
    #[arg(long, visible_alias = "map", default_value = "0")]
    layout: String,
    /// The discount of the values printed.
    #[arg(long, default_value_t = 0.9)]
    gamma: f64,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// The most steps of the runs the bounds consider (a test episode's limit).
const MAX_STEPS: u32 = 100;

fn load(spec: &str) -> Result<Layout> {
    Layout::load(spec).with_context(|| format!("cannot load zones layout `{spec}`"))
}

pub fn run(cmd: ZonesCommand) -> Result<()> {
    match cmd {
        ZonesCommand::Show(a) => {
            let l = load(&a.layout)?;
            out!("{}", draw(&l, l.start));
            out!("{l}");
        }
        ZonesCommand::Reference(a) => {
            anyhow::ensure!(a.gamma > 0.0 && a.gamma <= 1.0, "--gamma must be in (0, 1]");
            let l = load(&a.layout)?;
            let v = vocab();
            let mut set = TaskSet::load(&a.tasks, Some(&v))
                .with_context(|| format!("cannot load tasks `{}`", a.tasks))?;
            let fs = set.formulas();
            let automaton = Automaton::build(&mut set.store, &v, &fs, &Alphabet::AllLabels)?;
            let bounds = bounds(&l, &automaton, MAX_STEPS);
            let order = |o: &[usize]| -> Vec<&str> {
                o.iter().map(|&i| l.zones[i].colour.name()).collect()
            };
            if a.json {
                let tasks: Vec<_> = set
                    .tasks
                    .iter()
                    .zip(&bounds)
                    .map(|(t, b)| {
                        let (r, p, o) = (&b.reference, b.pursuit, &b.optimum);
                        json!({
                            "formula": t.source,
                            "order": r.order,
                            "colours": order(&r.order),
                            "length": r.length,
                            "steps": r.steps,
                            "value": r.value(a.gamma),
                            "checked": r.checked,
                            "detour": r.detour,
                            "pursuit_steps": p,
                            "pursuit_value": value_of(p, a.gamma),
                            "optimum_lower": o.lower,
                            "optimum_upper": o.upper,
                            "optimum_steps": o.exact(),
                            "optimum_value": o.exact().map(|s| value_of(Some(s), a.gamma)),
                            "optimum_walls_excluded": o.walls_excluded,
                        })
                    })
                    .collect();
                outln!("{}", json!({ "gamma": a.gamma, "tasks": tasks }));
            } else {
                outln!(
                    "{:>2}  {:<10} {:>4}  {:<8}  {:<6}  {:>7}  {:<8}  {:>7}  {:<8}  zones",
                    "#",
                    "task",
                    "T",
                    "γ^(T−1)",
                    "length",
                    "pursuit",
                    "its value",
                    "optimum",
                    "its value"
                );
                for (i, b) in bounds.iter().enumerate() {
                    let (r, p, o) = (&b.reference, b.pursuit, &b.optimum);
                    let steps = r.steps.map_or_else(|| "-".to_string(), |s| s.to_string());
                    let ps = p.map_or_else(|| "-".to_string(), |s| s.to_string());
                    let mut notes = Vec::new();
                    if r.detour {
                        notes.push("detour");
                    }
                    if !r.checked && r.steps.is_some_and(|s| s > 0) {
                        notes.push("unchecked");
                    }
                    let (os, ov) = match (o.exact(), o.upper) {
                        (Some(s), _) => {
                            (s.to_string(), format!("{:.6}", value_of(Some(s), a.gamma)))
                        }
                        (None, Some(u)) if o.certified => {
                            (format!("{}-{u}", o.lower), "-".to_string())
                        }
                        (None, Some(u)) => (format!("≤{u}"), "-".to_string()),
                        (None, None) => ("-".to_string(), "-".to_string()),
                    };
                    if !o.walls_excluded {
                        notes.push("walls-not-excluded");
                    }
                    outln!(
                        "{i:>2}  {:<10} {steps:>4}  {:.6}  {:.4}  {ps:>7}  {:.6}  {os:>7}  {ov:<8}  {} {}",
                        set.task_name(i),
                        r.value(a.gamma),
                        r.length,
                        value_of(p, a.gamma),
                        order(&r.order).join(" "),
                        notes.join(" "),
                    );
                }
            }
        }
    }
    Ok(())
}
