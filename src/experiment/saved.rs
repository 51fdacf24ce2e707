//! Saving a trained agent into its run folder and reading it back.

use std::fs;
use std::path::Path;

use anyhow::{Context, Result};

use crate::algo::Agent;
use crate::ltl::Automaton;
use crate::run::{RunConfig, AGENT_FILE, CONFIG_FILE, SUBTASKS_FILE};

use super::agents::build_agent;
use super::run_folder::write_atomic;
use super::world::{BoxedAgent, Craft, Setup, World};

/// Writes what [`load_agent`] reads of a trained agent into the run folder `out`:
/// `agent.bin`, the network weights (`weights*.safetensors`) and `subtasks.json`
/// (the sub-tasks of `automaton`, in member order).
pub fn save_agent<A>(out: &Path, automaton: &Automaton, agent: &dyn Agent<A>) -> Result<()> {
    let mut bytes = Vec::new();
    agent.save(&mut bytes).context("cannot save the agent")?;
    write_atomic(&out.join(AGENT_FILE), &bytes)?;
    agent
        .export_weights(out)
        .context("cannot write the network weights")?;
    let a = automaton;
    let subtasks: Vec<&str> = a.subtasks().map(|q| a.states()[q].text.as_str()).collect();
    write_atomic(
        &out.join(SUBTASKS_FILE),
        serde_json::to_string_pretty(&subtasks)?.as_bytes(),
    )
}

/// Rebuilds the agent saved in the run folder `dir` (by a run with `RunOptions::save`,
/// `lpopl train --save`; or a folder with only its weights, see [`load_agent_in`]), on the map `map` if given (it must have the same objects'
/// layout size for a DQN agent, and the same size for a tabular one).
pub fn load_agent(dir: &Path, map: Option<&str>) -> Result<(RunConfig, Setup, Box<dyn Agent>)> {
    load_agent_in(&Craft, dir, |cfg| {
        if let Some(m) = map {
            cfg.map = m.to_string();
        }
    })
}

/// A saved agent read back: its configuration, problem and agent.
pub type Loaded<E> = (RunConfig, Setup<E>, BoxedAgent<E>);

/// Like [`load_agent`], in any world; `adjust` may change the configuration read
/// from the folder before the problem is built. The agent's full state comes from
/// `agent.bin`; a folder without it but with the network weights
/// (`weights*.safetensors`, a shipped model) gives an agent that acts greedily as
/// the saved one did (for the learners that read their weights back:
/// `shared-dqn`).
pub fn load_agent_in<W: World>(
    world: &W,
    dir: &Path,
    adjust: impl FnOnce(&mut RunConfig),
) -> Result<Loaded<W::Env>> {
    let path = dir.join(CONFIG_FILE);
    let mut cfg = crate::run::Settings::from_file(&path)
        .resolve()
        .with_context(|| format!("{} is not a run configuration", dir.display()))?;
    adjust(&mut cfg);
    let (tasks, present) = world.run_tasks(&cfg)?;
    let n = *present.last().expect("one stage at least");
    let mut su = world.setup(&cfg, tasks, n)?;
    let mut agent = build_agent(world, &cfg, &mut su)?;
    // The run names its tasks by file: the sub-tasks the agent was saved with must
    // be the ones that file gives now.
    if let Ok(text) = fs::read_to_string(dir.join(SUBTASKS_FILE)) {
        let saved: Vec<String> = serde_json::from_str(&text).with_context(|| {
            format!(
                "{} is not a list of formulas",
                dir.join(SUBTASKS_FILE).display()
            )
        })?;
        let a = &su.problem.automaton;
        let now: Vec<&str> = a.subtasks().map(|q| a.states()[q].text.as_str()).collect();
        anyhow::ensure!(
            saved == now,
            "{}: the agent was saved with other sub-tasks than its task file `{}` gives now \
             ({} then, {} now): has the file changed?",
            dir.display(),
            cfg.tasks,
            saved.len(),
            now.len()
        );
    }
    read_agent(dir, agent.as_mut())?;
    Ok((cfg, su, agent))
}

/// Reads the agent saved in `dir` into `agent`: its full state from `agent.bin`,
/// or, in a folder that has only the network weights (a shipped model, such as
/// `models/letter`), those weights, which is all a greedy evaluation needs.
fn read_agent<A>(dir: &Path, agent: &mut dyn Agent<A>) -> Result<()> {
    let path = dir.join(AGENT_FILE);
    match fs::read(&path) {
        Ok(bytes) => agent
            .load(&mut bytes.as_slice())
            .with_context(|| format!("{} does not fit this configuration and map", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && has_weights(dir) => agent
            .import_weights(dir)
            .with_context(|| format!("cannot read the network weights in {}", dir.display())),
        Err(e) => Err(e).with_context(|| {
            format!(
                "cannot read {} (train with --save to keep the agent)",
                path.display()
            )
        }),
    }
}

/// Whether `dir` holds network weights (`weights*.safetensors`).
fn has_weights(dir: &Path) -> bool {
    fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().any(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            name.starts_with("weights") && name.ends_with(".safetensors")
        })
    })
}
