//! `lpopl eval`: run a saved agent's greedy policy on each task and show it.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};

use lpopl::algo::Tasks;
use lpopl::algo::{normalise, run_episode};
use lpopl::compose::run::{
    compose_eval, cosafe_omega_eval, letter_eval, omega_eval, zones_eval, zones_rollouts,
    ComposeReport, EvalOptions,
};
use lpopl::compose::Rule;
use lpopl::env::craft::CraftWorld;
use lpopl::env::letter::{self, LetterWorld};
use lpopl::env::zones::{draw_path, ZonesWorld};
use lpopl::env::Env;
use lpopl::experiment::letter::Letter;
use lpopl::experiment::omega;
use lpopl::experiment::saved::{load_agent, load_agent_in};
use lpopl::experiment::transfer::zero_shot;
use lpopl::experiment::world::{BoxedAgent, Setup};
use lpopl::experiment::zones::{evaluate_on, Zones};
use lpopl::run::{read_automata, AutomatonTask, RunConfig, WorldKind};

#[derive(Args)]
#[command(group(clap::ArgGroup::new("new").args(["tasks", "automaton"]).multiple(true)))]
pub struct EvalArgs {
    /// A run folder trained with `--save`.
    #[arg(long)]
    load: PathBuf,
    /// The map to evaluate on [default: the run's]; in the zones world the agent
    /// keeps the features it learned on (`zones.observation`).
    #[arg(long)]
    map: Option<String>,
    /// Evaluate on these tasks instead of the training ones (a built-in set or a
    /// task file), zero-shot: each task's sub-tasks, which of them the agent has
    /// learned, and a greedy run of every task whose sub-tasks are all learned
    /// (LPOPL only). On a run trained under `--semantics ltl`, formulas over
    /// infinite traces, evaluated as with --automaton.
    #[arg(long, value_name = "FILE")]
    tasks: Option<String>,
    /// On a run trained under `--semantics ltl`: evaluate on this task instead of
    /// the training ones, a limit-deterministic Büchi automaton in an HOA file
    /// (repeatable; with --tasks, both), zero-shot: run by the agent where each
    /// initial state behaves as a sub-task the run learned, else composed from
    /// them (`--compose safe`; `off` refuses it).
    #[arg(long, value_name = "FILE.hoa")]
    automaton: Vec<PathBuf>,
    /// Print the result as JSON (with --tasks, or on a run trained under
    /// `--semantics ltl`).
    #[arg(long)]
    json: bool,
    /// With --tasks (or --automaton): how tasks whose sub-tasks are not all
    /// learned are run. `safe`: planned for with the learned sub-tasks as options,
    /// never one that may falsify the task (see docs/zero-shot.md; on a run trained
    /// under `--semantics ltl`, the plan that maximises the discounted accepting
    /// transitions, see docs/ltl.md); `relaxed`: LTL-Transfer's relaxed option
    /// matching, for comparison; `off`: not run (coverage only).
    #[arg(long, value_enum, default_value = "safe", requires = "new")]
    compose: ComposeMode,
    /// With --tasks and composition: evaluate under this slip probability
    /// [default: the run's].
    #[arg(long, requires = "tasks")]
    slip: Option<f64>,
    /// With --tasks and composition: episodes per task (seeds from the run's; on a
    /// letter run each episode on its own layout, see docs/letter.md).
    #[arg(long, default_value_t = 1, requires = "tasks")]
    episodes: u32,
    /// With --compose safe: the largest probability of falsifying the task an
    /// option may have to be allowed.
    #[arg(long, default_value_t = 0.0, requires = "tasks")]
    tolerance: f64,
    /// With --compose safe: interrupt a running option as soon as another is worth
    /// more from the state reached, choosing again after every step (`on`), or only
    /// when an option ends (`off`). [default: on for letter runs, off for craft runs]
    #[arg(long, value_name = "on|off", value_parser = on_off, requires = "tasks")]
    interrupt: Option<bool>,
    /// With --compose safe: also try the options that end at a label the task
    /// ignores (waypoints), so that a plan may go by way of a letter or object the
    /// task does not mention (`on`; on a zones run only where no plan progresses
    /// without them), or only those whose exit is the task's progress (`off`).
    /// [default: on for letter and zones runs, off for craft runs]
    #[arg(long, value_name = "on|off", value_parser = on_off, requires = "tasks")]
    waypoints: Option<bool>,
    /// With --tasks on a zones run: the options the planner looks ahead from the
    /// robot's state (each option's exit one rollout in a copy of the world).
    #[arg(long, default_value_t = 3, requires = "tasks")]
    depth: u32,
    /// With --tasks on a zones run: a pair at the planning depth is worth
    /// satisfying the task after this many steps for each task edge left
    /// (0: nothing).
    #[arg(long, default_value_t = 10, requires = "tasks")]
    leaf_steps: u32,
    /// With --tasks on a zones run: interrupt a running option every K steps and
    /// choose again from the state reached (0: only when it ends).
    #[arg(long, value_name = "K", default_value_t = 1, requires = "tasks")]
    interrupt_every: u32,
    /// The semantics the run must have been trained under (`cosafe`, `ltlf` or
    /// `ltl`); the run's own is used either way, this only checks it (and
    /// `--tasks` are read under it). On a letter-world run, `ltl` reads `--tasks`
    /// as tasks that never end, composed from its co-safe sub-tasks on every
    /// episode's layout (see docs/ltl.md). [default: the run's]
    #[arg(long, value_enum)]
    semantics: Option<lpopl::ltl::Semantics>,
    /// Show each task's trajectory: `text` draws the map with the path (`*` empty
    /// cells, `+` shelter cells, `@` the last position; on a zones run, `*` the
    /// ground the robot crossed and `A` where it ended; on a letter run, the
    /// layout with the path, with --tasks each task's first episode).
    #[arg(long, value_name = "text")]
    render: Option<String>,
}

/// Reads `on` or `off`.
fn on_off(s: &str) -> Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(format!("takes `on` or `off` (got `{s}`)")),
    }
}

/// How `eval --tasks` runs uncovered tasks.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ComposeMode {
    /// Plan with exit models; options that may falsify the task are not allowed.
    Safe,
    /// LTL-Transfer's relaxed matching (for comparison).
    Relaxed,
    /// No composition: coverage, and greedy runs of the covered tasks only.
    Off,
}

pub fn run(a: EvalArgs) -> Result<()> {
    if let Some(r) = a.render.as_deref().filter(|&r| r != "text") {
        bail!("--render takes `text` (got `{r}`)");
    }
    let path = a.load.join(lpopl::run::CONFIG_FILE);
    let run = lpopl::run::Settings::from_file(&path)
        .resolve()
        .with_context(|| format!("{} is not a run configuration", a.load.display()))?;
    if let Some(want) = a.semantics.filter(|&w| w != run.train.semantics) {
        let cosafe = run.train.semantics == lpopl::ltl::Semantics::Cosafe;
        if want == lpopl::ltl::Semantics::Ltl && cosafe && run.world != WorldKind::Zones {
            return cosafe_omega(&a, run.world);
        }
        bail!(
            "{} was trained under --semantics {}, not {want}: an agent's sub-tasks are \
             formulas of its own semantics (a co-safe run of the craft or the letter world \
             composes tasks that never end from its sub-tasks)",
            a.load.display(),
            run.train.semantics
        );
    }
    if run.train.semantics == lpopl::ltl::Semantics::Ltl {
        return omega_run(&a, &run);
    }
    refuse_automaton(&a, &run)?;
    if a.json && a.tasks.is_none() {
        bail!("--json goes with --tasks, or with a run trained under --semantics ltl");
    }
    if let Some(tasks) = &a.tasks {
        let rollouts = a.depth != 3 || a.leaf_steps != 10 || a.interrupt_every != 1;
        if rollouts && run.world != WorldKind::Zones {
            bail!(
                "--depth, --leaf-steps and --interrupt-every set the rollout planner of zones \
                 runs; {} is not one",
                a.load.display()
            );
        }
        if run.world == WorldKind::Letter {
            return letter_tasks(&a, tasks);
        }
        if a.render.is_some() {
            bail!("--render is not available with --tasks");
        }
        if run.world == WorldKind::Zones {
            return zones_tasks(&a, tasks);
        }
        return new_tasks(&a, tasks);
    }
    let render = a.render.is_some();
    if run.world == WorldKind::Zones {
        let (cfg, setup, agent) = load_agent_in(&Zones, &a.load, |cfg| {
            if let Some(m) = &a.map {
                evaluate_on(cfg, m);
            }
        })?;
        return each_task(&cfg, &setup, agent, ZonesWorld::position, |env, path| {
            render.then(|| {
                let mut all = vec![env.layout().start];
                all.extend_from_slice(path);
                draw_path(env.layout(), &all)
            })
        });
    }
    if run.world == WorldKind::Letter {
        let (cfg, setup, agent) = load_agent_in(&Letter, &a.load, |cfg| {
            if let Some(m) = &a.map {
                cfg.map = m.clone();
            }
        })?;
        return each_task(&cfg, &setup, agent, LetterWorld::position, |env, path| {
            render.then(|| {
                let mut all = vec![letter::START];
                all.extend_from_slice(path);
                letter::draw_path(env.layout(), &all)
            })
        });
    }
    let (cfg, setup, agent) = load_agent(&a.load, a.map.as_deref())?;
    each_task(&cfg, &setup, agent, CraftWorld::position, |env, path| {
        render.then(|| {
            let map = env.map().to_string();
            let mut grid: Vec<Vec<char>> = map.lines().map(|l| l.chars().collect()).collect();
            for (i, &(r, c)) in path.iter().enumerate() {
                if let Some(cell) = grid.get_mut(r).and_then(|row| row.get_mut(c)) {
                    // `*` a visited empty cell, `+` a visited shelter cell, `@` the
                    // last position; objects stay as they are.
                    *cell = match *cell {
                        _ if i + 1 == path.len() => '@',
                        ' ' | 'A' | '*' => '*',
                        's' | '+' => '+',
                        other => other,
                    };
                }
            }
            grid.into_iter()
                .map(|row| row.into_iter().collect::<String>() + "\n")
                .collect()
        })
    })
}

/// Each task's test run by the saved agent (greedy, or the actor's mean): a line
/// with its steps, the optimum and the score, then what `draw` makes of the
/// world and the positions after each step (`at`), if anything; last the mean.
fn each_task<E: Env + Clone, P>(
    cfg: &RunConfig,
    setup: &Setup<E>,
    mut agent: BoxedAgent<E>,
    at: impl Fn(&E) -> P,
    draw: impl Fn(&E, &[P]) -> Option<String>,
) -> Result<()> {
    let p = &setup.problem;
    let mut env = p.env.clone();
    let mut features = Vec::new();
    let mut scores = Vec::new();
    for task in 0..p.num_tasks() {
        let mut path = vec![];
        let reward = run_episode(
            p,
            agent.as_mut(),
            &cfg.train,
            &mut env,
            &mut features,
            task,
            cfg.train.seed,
            |e: &E| path.push(at(e)),
        )?;
        let score = normalise(reward, p.optimal[task]);
        scores.push(score);
        let optimal = setup.optimal_steps[task].map_or("—".into(), |s| s.to_string());
        outln!(
            "{:<10} steps {:>3} (optimal {:>3})  normalised reward {:.3}",
            setup.tasks.task_name(task),
            path.len(),
            optimal,
            score
        );
        if let Some(picture) = draw(&env, &path) {
            for row in picture.lines() {
                outln!("  {row}");
            }
        }
    }
    outln!(
        "mean normalised reward {:.3}",
        scores.iter().sum::<f64>() / scores.len().max(1) as f64
    );
    Ok(())
}

/// The options of a composed evaluation: `rule` and the flags, the tolerance checked.
fn eval_options(a: &EvalArgs, rule: Rule) -> Result<EvalOptions> {
    if !(0.0..=1.0).contains(&a.tolerance) {
        bail!(
            "--tolerance takes a probability in [0, 1] (got {})",
            a.tolerance
        );
    }
    if rule == Rule::Relaxed && a.waypoints == Some(true) {
        bail!("--waypoints on is for the safe rule's planner; --compose relaxed matches options by their guards");
    }
    Ok(EvalOptions {
        rule,
        slip: a.slip,
        episodes: a.episodes,
        tolerance: a.tolerance,
        interrupt: a.interrupt,
        waypoints: a.waypoints,
    })
}

/// `eval --tasks`: coverage and zero-shot scores on another task set.
fn new_tasks(a: &EvalArgs, tasks: &str) -> Result<()> {
    let rule = match a.compose {
        ComposeMode::Safe => Some(Rule::Safe),
        ComposeMode::Relaxed => Some(Rule::Relaxed),
        ComposeMode::Off => None,
    };
    if let Some(rule) = rule {
        let opts = eval_options(a, rule)?;
        let r = compose_eval(&a.load, tasks, a.map.as_deref(), opts)?;
        if a.json {
            outln!("{}", serde_json::to_string_pretty(&r)?);
        } else {
            print_composed(&r);
        }
        return Ok(());
    }
    if a.slip.is_some()
        || a.episodes != 1
        || a.tolerance != 0.0
        || a.interrupt.is_some()
        || a.waypoints.is_some()
    {
        bail!(
            "--slip, --episodes, --tolerance, --interrupt and --waypoints need composition \
             (--compose safe or relaxed)"
        );
    }
    let z = zero_shot(&a.load, tasks, a.map.as_deref())?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&z)?);
        return Ok(());
    }
    for t in &z.tasks {
        let learned = t.learned.iter().filter(|&&l| l).count();
        match t.score {
            Some(score) => outln!(
                "{:<12} covered    {}/{} sub-tasks learned  steps {:>3} (optimal {:>3})  normalised reward {:.3}",
                t.name,
                learned,
                t.subtasks.len(),
                t.steps.unwrap_or(0),
                t.optimal_steps.map_or("—".into(), |s| s.to_string()),
                score
            ),
            None => outln!(
                "{:<12} uncovered  {}/{} sub-tasks learned  not run; missing: {}",
                t.name,
                learned,
                t.subtasks.len(),
                t.missing.join(" ; ")
            ),
        }
        outln!("    {}", t.formula);
        for (s, l) in t.subtasks.iter().zip(&t.learned) {
            outln!("      {} {}", if *l { "learned" } else { "missing" }, s);
        }
    }
    outln!(
        "covered {} of {} tasks; mean normalised reward of the covered: {}",
        z.covered,
        z.tasks.len(),
        z.mean_score.map_or("—".to_string(), |m| format!("{m:.3}"))
    );
    Ok(())
}

/// The composition rule of a protocol evaluation on a `world` run, which runs
/// every task (`--compose off` is refused).
fn protocol_rule(a: &EvalArgs, world: &str) -> Result<Rule> {
    match a.compose {
        ComposeMode::Safe => Ok(Rule::Safe),
        ComposeMode::Relaxed => Ok(Rule::Relaxed),
        ComposeMode::Off => bail!(
            "--compose off is for craft-world runs: a {world} run is evaluated by the \
             protocol, every task run (composed where not covered)"
        ),
    }
}

/// `eval --tasks` on a letter-world run: the field's protocol, every episode on
/// its own layout; with `--render text`, each task's first episode drawn.
fn letter_tasks(a: &EvalArgs, tasks: &str) -> Result<()> {
    let opts = eval_options(a, protocol_rule(a, "letter")?)?;
    let (r, first) = letter_eval(&a.load, tasks, a.map.as_deref(), opts)?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print_composed(&r);
        print_protocol(&r);
    }
    if a.render.is_some() {
        for (t, ep) in r.tasks.iter().zip(&first) {
            outln!("{} (first episode, {} steps)", t.formula, ep.path.len() - 1);
            for row in letter::draw_path(&ep.layout, &ep.path).lines() {
                outln!("  {row}");
            }
        }
    }
    Ok(())
}

/// `eval --tasks` on a zones run: the field's protocol, every episode on its own
/// layout, the uncovered tasks composed by rollouts.
fn zones_tasks(a: &EvalArgs, tasks: &str) -> Result<()> {
    let opts = eval_options(a, protocol_rule(a, "zones")?)?;
    let rcfg = zones_rollouts(a.depth, a.leaf_steps, a.interrupt_every);
    let r = zones_eval(&a.load, tasks, a.map.as_deref(), opts, rcfg)?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print_composed(&r);
        print_protocol(&r);
    }
    Ok(())
}

/// Each task's line of the field's protocol.
fn print_protocol(r: &ComposeReport) {
    for (t, p) in r
        .tasks
        .iter()
        .filter_map(|t| Some((t, t.protocol.as_ref()?)))
    {
        outln!(
            "{}: success {:.3}, violation {:.3}, mean steps {} (optimal {}), mean score {:.3}",
            t.formula,
            p.success,
            p.violation,
            p.mean_steps.map_or("—".into(), |m| format!("{m:.2}")),
            p.optimal_mean_steps
                .map_or("—".into(), |m| format!("{m:.2}")),
            p.mean_score
        );
    }
}

/// The short table of a composed evaluation.
fn print_composed(r: &ComposeReport) {
    outln!(
        "{:>4}  {:<8}  {:<9}  {:>5}  {:>7}  {:>5}  formula",
        "task",
        "plan",
        "outcome",
        "steps",
        "optimal",
        "score"
    );
    for (i, t) in r.tasks.iter().enumerate() {
        let outcome = serde_json::to_value(t.outcome)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        outln!(
            "{:>4}  {:<8}  {:<9}  {:>5}  {:>7}  {:>5.3}  {}",
            i,
            t.plan,
            outcome,
            t.steps.map_or("—".into(), |s| s.to_string()),
            t.optimal_steps.map_or("—".into(), |s| s.to_string()),
            t.score,
            t.formula
        );
        if !t.missing.is_empty() {
            outln!("      no option realises: {}", t.missing.join(" ; "));
        }
    }
    let n = r.tasks.len() as u32 * r.episodes;
    outln!(
        "{} tasks x {} episodes (slip {}, rule {:?}): satisfied {} ({:.2}), falsified {}, \
         timeout {}, no plan {} tasks ({} covered by learned sub-tasks)",
        r.tasks.len(),
        r.episodes,
        r.slip,
        r.rule,
        r.satisfied,
        f64::from(r.satisfied) / f64::from(n.max(1)),
        r.falsified,
        r.timeout,
        r.no_plan,
        r.learned
    );
    outln!(
        "mean score {:.3}; of the satisfied {}",
        r.mean_score,
        r.mean_score_satisfied
            .map_or("—".into(), |m| format!("{m:.3}"))
    );
    eprintln!(
        "exit models {:.2} s, planning {:.2} s, total {:.2} s",
        r.exit_seconds, r.plan_seconds, r.total_seconds
    );
}

/// The flags given that set the planners of co-safe tasks (exit models or
/// rollouts), which tasks that never end do not take.
fn cosafe_planner_flags(a: &EvalArgs) -> Vec<&'static str> {
    [
        (a.tolerance != 0.0, "--tolerance"),
        (a.interrupt.is_some(), "--interrupt"),
        (a.waypoints.is_some(), "--waypoints"),
        (a.depth != 3, "--depth"),
        (a.leaf_steps != 10, "--leaf-steps"),
        (a.interrupt_every != 1, "--interrupt-every"),
    ]
    .into_iter()
    .filter_map(|(on, flag)| on.then_some(flag))
    .collect()
}

/// `eval --tasks FILE --semantics ltl` on a co-safe run (craft or letter world):
/// tasks that never end, composed from its sub-tasks, evaluated exactly.
fn cosafe_omega(a: &EvalArgs, world: WorldKind) -> Result<()> {
    let Some(tasks) = &a.tasks else {
        bail!("--semantics ltl on a co-safe run goes with --tasks (the tasks that never end)");
    };
    let mut given = cosafe_planner_flags(a);
    given.extend(
        [
            (a.compose != ComposeMode::Safe, "--compose"),
            (a.render.is_some(), "--render"),
            (!a.automaton.is_empty(), "--automaton"),
        ]
        .into_iter()
        .filter_map(|(on, flag)| on.then_some(flag)),
    );
    if !given.is_empty() {
        bail!(
            "{}: not for tasks that never end composed from co-safe sub-tasks (each is \
             planned for exactly)",
            given.join(", ")
        );
    }
    let r = cosafe_omega_eval(&a.load, world, tasks, a.map.as_deref(), a.slip, a.episodes)?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    let rows = r.tasks.iter().map(|t| OmegaRow {
        task: &t.task,
        probability: (t.probability, t.optimal_probability),
        visits: (t.accepting_visits, t.optimal_accepting_visits),
        score: t.score,
        note: "",
    });
    print_omega(r.horizon, rows);
    eprintln!("{} episodes a task, {:.1} s", r.episodes, r.seconds);
    Ok(())
}

/// One line of the table of tasks that never end: the plan's or the agent's
/// probability and accepting transitions, each beside the best.
struct OmegaRow<'a> {
    task: &'a str,
    probability: (f64, f64),
    visits: (f64, f64),
    score: f64,
    note: &'a str,
}

/// Prints the table of tasks that never end over `horizon` steps.
fn print_omega<'a>(horizon: u64, rows: impl Iterator<Item = OmegaRow<'a>>) {
    outln!(
        "    task              probability (best)     accepting transitions in {horizon} steps (best)  score"
    );
    for (i, r) in rows.enumerate() {
        outln!(
            "{i:>2}  {:<17} {:.6} ({:.6})   {:>10.3} ({:.3})  {:.4}{}",
            r.task,
            r.probability.0,
            r.probability.1,
            r.visits.0,
            r.visits.1,
            r.score,
            r.note
        );
    }
}

/// `--automaton` on a run not trained under `--semantics ltl`: refused.
fn refuse_automaton(a: &EvalArgs, run: &RunConfig) -> Result<()> {
    if a.automaton.is_empty() {
        return Ok(());
    }
    bail!(
        "--automaton evaluates runs trained under --semantics ltl; {} was trained under \
         --semantics {}",
        a.load.display(),
        run.train.semantics
    )
}

/// `eval --load` on a run trained under `--semantics ltl`: every task's exact
/// probability and accepting transitions, the greedy policy's beside the best.
fn omega_run(a: &EvalArgs, run: &RunConfig) -> Result<()> {
    if a.render.is_some() || a.map.is_some() {
        bail!("--map and --render are not available on a run trained under --semantics ltl");
    }
    let other = if a.tasks.is_some() || !a.automaton.is_empty() {
        let mut automata: Vec<AutomatonTask> = (a.automaton.iter())
            .map(|p| AutomatonTask::File(p.display().to_string()))
            .collect();
        read_automata(&mut automata, Some(&lpopl::env::craft::vocab()))?;
        let tasks = a.tasks.as_deref().map(Tasks::from);
        Some(omega::other_tasks(tasks.as_ref(), &automata)?)
    } else {
        None
    };
    let compose = match a.compose {
        ComposeMode::Safe => true,
        ComposeMode::Off => false,
        ComposeMode::Relaxed => bail!(
            "--compose relaxed matches the options of co-safe tasks; tasks that never end \
             are composed with --compose safe"
        ),
    };
    let mut given = cosafe_planner_flags(a);
    if a.episodes != 1 {
        given.push("--episodes");
    }
    if !given.is_empty() {
        bail!(
            "{}: for the composition of co-safe tasks only; on a run trained under \
             --semantics ltl the evaluation is exact and the plan chooses at every step",
            given.join(", ")
        );
    }
    let mut run = run.clone();
    if let Some(slip) = a.slip {
        run.slip = slip;
    }
    let results = omega_eval(&a.load, &run, other.as_deref(), compose)?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "horizon": run.omega.horizon,
                "tasks": results,
            }))?
        );
        return Ok(());
    }
    let rows = results.iter().map(|r| OmegaRow {
        task: &r.task,
        probability: (r.probability, r.optimal_probability),
        visits: (r.accepting_visits, r.optimal_accepting_visits),
        score: r.score,
        note: if r.composed { "  composed" } else { "" },
    });
    print_omega(run.omega.horizon, rows);
    Ok(())
}
