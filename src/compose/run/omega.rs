//! `lpopl eval --load RUN --tasks FILE` (and `--automaton`) on a run trained under
//! `--semantics ltl`: each task run by the agent where its sub-tasks cover it, or
//! composed from them ([`crate::compose::omega`]), evaluated exactly.

use std::path::Path;

use anyhow::{bail, Result};

use crate::algo::omega::GreedyTable;
use crate::compose::omega::{plan, reacts, OmegaOption};
use crate::env::craft;
use crate::experiment::omega::{evaluate, load_saved, results_of, TaskResult};
use crate::ltl::{Label, Ldba, NotCovered, TaskLdba};
use crate::run::RunConfig;

/// Every task's result for the agent saved in the run folder `dir` (an `ltl` run
/// trained with `--save`): the run's own tasks, or with `other`, those (each a
/// name and its automaton), zero-shot.
///
/// A task of `other` whose automaton's initial states each behave as one of the
/// run's sub-tasks on every label of the world ([`TaskLdba::cover`]) is run by
/// the agent as it is: it has learned it. With `compose`, any other task is
/// planned for with the run's sub-tasks as options. Either way its results are
/// exact for its own automaton.
///
/// # Errors
/// If the folder holds no such run or agent, or a task of `other` reads a
/// proposition none of the run's tasks reads, or (without `compose`) is not
/// covered (named, with the reason).
pub fn omega_eval(
    dir: &Path,
    cfg: &RunConfig,
    other: Option<&[(String, Ldba)]>,
    compose: bool,
) -> Result<Vec<TaskResult>> {
    let (su, table) = load_saved(dir, cfg)?;
    let h = cfg.omega.horizon;
    let Some(other) = other else {
        return Ok(results_of(&su, &table, h));
    };
    let vocab = craft::vocab();
    let labels = su.env.labels();
    let options = options(&su.ldba, &table, &labels);
    let mut out = Vec::new();
    for (name, ldba) in other {
        let r = match su.ldba.cover(ldba, &vocab) {
            Ok(start) => {
                let ldba = su.ldba.clone().with_tasks(vec![start]);
                evaluate(&su.env, &ldba, &table, name, h, false)
            }
            Err(NotCovered::State(_)) if compose => {
                let task = TaskLdba::merged(std::slice::from_ref(ldba), &vocab, &labels);
                let plan = plan(&su.env, &task, &options, &labels, table.discounts);
                evaluate(&su.env, &task, &plan.table, name, h, true)
            }
            Err(why) => {
                let rule = match why {
                    NotCovered::Prop(_) => "no sub-task of the run reacts to it",
                    NotCovered::State(_) => {
                        "a task runs when each of its initial states behaves as a sub-task \
                         of the run on every label of the world, or with --compose safe"
                    }
                };
                bail!(
                    "task `{name}` cannot be evaluated zero-shot on {}: {why} ({rule})",
                    dir.display()
                )
            }
        };
        out.push(r);
    }
    Ok(out)
}

/// The sub-tasks of `ldba` as options: each state's greedy action in `table`
/// and the labels of `labels` it reacts to.
fn options(ldba: &TaskLdba, table: &GreedyTable, labels: &[Label]) -> Vec<OmegaOption> {
    let ns = table.states;
    (0..ldba.num_states())
        .map(|q| OmegaOption {
            action: table.action[q * ns..(q + 1) * ns].to_vec(),
            reacts: labels.iter().map(|&l| reacts(ldba, q, l)).collect(),
        })
        .collect()
}
