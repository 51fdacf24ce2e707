//! `lpopl optimal`: the fewest steps and optimal value of every task on a map; for
//! tasks that never end (`--semantics ltl`), the largest probability of satisfying
//! each and the most accepting transitions in its first `--horizon` steps (and,
//! with `--discounted G,GB`, those of the exact optimum of the learners'
//! discounted objective).

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use lpopl::env::craft::{vocab, CraftConfig, CraftMap, CraftWorld};
use lpopl::eval::optimal::task_optima;
use lpopl::ltl::{Semantics, TaskSet};

/// The discount of the values printed.
const GAMMA: f64 = 0.9;

#[derive(Args)]
pub struct OptimalArgs {
    /// A task file, or `sequence`, `interleaving`, `safety`.
    #[arg(long)]
    tasks: String,
    /// A map file, or `0`..`9` for the paper's maps.
    #[arg(long)]
    map: String,
    /// The slip probability (values by value iteration when positive).
    #[arg(long, default_value_t = 0.0)]
    slip: f64,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// How the tasks are read: `cosafe`, `ltlf` or `ltl` (infinite traces: the
    /// largest probability of satisfying each task, and the most expected
    /// accepting transitions in the first `--horizon` steps).
    #[arg(long, value_enum, default_value_t = Semantics::Cosafe)]
    semantics: Semantics,
    /// With --semantics ltl: the steps over which accepting transitions are
    /// counted.
    #[arg(long, default_value_t = 1000)]
    horizon: u64,
    /// With --semantics ltl: `GAMMA,GAMMA_B`, the discounts of a learner
    /// (`train.gamma`, `omega.accepting_discount`); also prints the probability
    /// and accepting transitions of the exact optimum of its discounted
    /// objective, what a learner with these discounts reaches at best.
    #[arg(long, value_delimiter = ',', num_args = 1)]
    discounted: Option<Vec<f64>>,
}

pub fn run(args: OptimalArgs) -> Result<()> {
    if args.discounted.is_some() && args.semantics != Semantics::Ltl {
        anyhow::bail!("--discounted is for tasks that never end (--semantics ltl)");
    }
    let mut set = TaskSet::load_with(&args.tasks, Some(&vocab()), args.semantics)
        .with_context(|| format!("cannot load tasks `{}`", args.tasks))?;
    let map =
        CraftMap::load(&args.map).with_context(|| format!("cannot load map `{}`", args.map))?;
    let fs = set.formulas();
    let mask = fs.iter().fold(0, |m, &f| m | set.store.props(f).0);
    let config = CraftConfig {
        slip: args.slip,
        ..CraftConfig::for_tasks(lpopl::ltl::Label(mask))
    };
    let world = CraftWorld::new(map, config)?;
    let started = std::time::Instant::now();
    if args.semantics == Semantics::Ltl {
        return omega(&args, &mut set, &world, started);
    }
    let rows: Vec<(Option<u32>, f64)> = task_optima(
        &world,
        &mut set.store,
        &set.vocab,
        &fs,
        GAMMA,
        args.slip > 0.0,
    )?
    .into_iter()
    .map(|o| (o.steps, o.value))
    .collect();
    let seconds = started.elapsed().as_secs_f64();
    if args.json {
        let tasks: Vec<_> = set
            .tasks
            .iter()
            .zip(&rows)
            .map(|(t, (steps, value))| json!({"formula": t.source, "steps": steps, "value": value}))
            .collect();
        outln!("{}", json!({ "tasks": tasks }));
    } else {
        for (i, (steps, value)) in rows.iter().enumerate() {
            let steps = steps.map_or_else(|| "-".to_string(), |s| s.to_string());
            outln!("{i:>2}  {:<8} {steps:>4}  {value:.6}", set.task_name(i));
        }
        eprintln!("computed in {:.1} ms", seconds * 1e3);
    }
    Ok(())
}

/// `optimal --semantics ltl`: every task's largest probability of being satisfied
/// and most expected accepting transitions in `--horizon` steps.
fn omega(
    args: &OptimalArgs,
    set: &mut TaskSet,
    world: &CraftWorld,
    started: std::time::Instant,
) -> Result<()> {
    use lpopl::eval::omega::{discounted_table, max_probability, max_visits};
    use lpopl::eval::omega::{policy_probability, policy_visits};
    let discounts = args.discounted.as_deref().map(discounts).transpose()?;
    let fs = set.formulas();
    let ldba = lpopl::ltl::TaskLdba::build(&mut set.store, &set.vocab, &fs, &world.labels())?;
    let table = discounts.map(|d| discounted_table(world, &ldba, d));
    let h = args.horizon;
    // Per task: the best probability and visits, and the discounted optimum's.
    type Row = (f64, f64, Option<(f64, f64)>);
    let rows: Vec<Row> = (0..fs.len())
        .map(|t| {
            let p = max_probability(world, &ldba, t);
            let d = table.as_ref().map(|tb| {
                let dp = policy_probability(world, &ldba, t, tb);
                (dp, policy_visits(world, &ldba, t, tb, h))
            });
            (p, max_visits(world, &ldba, t, h), d)
        })
        .collect();
    let seconds = started.elapsed().as_secs_f64();
    if args.json {
        let tasks: Vec<_> = set
            .tasks
            .iter()
            .zip(&rows)
            .map(|(t, (p, v, d))| {
                let mut row = json!({"formula": t.source, "optimal_probability": p,
                       "optimal_accepting_visits": v});
                if let Some((dp, dv)) = d {
                    row["discounted_probability"] = json!(dp);
                    row["discounted_accepting_visits"] = json!(dv);
                }
                row
            })
            .collect();
        outln!("{}", json!({ "horizon": h, "tasks": tasks }));
    } else {
        let extra = match discounts {
            Some(_) => "  discounted optimum: probability, transitions (score)",
            None => "",
        };
        outln!("    task              probability  accepting transitions in {h} steps{extra}");
        for (i, (p, v, d)) in rows.iter().enumerate() {
            let d = d.map_or_else(String::new, |(dp, dv)| {
                let score = if *v > 0.0 { dv / v } else { 1.0 };
                format!("  {dp:.6}  {dv:.3} ({score:.4})")
            });
            outln!("{i:>2}  {:<17} {p:>11.6}  {v:.3}{d}", set.task_name(i));
        }
        eprintln!("computed in {:.1} ms", seconds * 1e3);
    }
    Ok(())
}

/// The discounts of `--discounted GAMMA,GAMMA_B`, with Bozkurt et al.'s reward.
fn discounts(v: &[f64]) -> Result<lpopl::algo::omega::Discounts> {
    let [g, gb] = v else {
        anyhow::bail!(
            "--discounted takes two numbers, GAMMA,GAMMA_B (got {})",
            v.len()
        );
    };
    if !(*g > 0.0 && *g < 1.0 && *gb > 0.0 && *gb < 1.0) {
        anyhow::bail!("--discounted {g},{gb}: both discounts must be in (0, 1)");
    }
    Ok(lpopl::algo::omega::Discounts::new(*g as f32, *gb as f32))
}
