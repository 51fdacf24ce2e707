//! The curriculum of the paper: tasks in a fixed order, each practised until it is
//! solved often enough.

use serde::{Deserialize, Serialize};

/// Settings of the curriculum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurriculumConfig {
    /// Success rate a task must exceed before moving on.
    /// [default: 0.9; 0.5 for tasks that mention `is_night` — the paper's safety setting]
    pub p_succ: Option<f64>,
    /// An episode counts as solved if it satisfies its task within this many steps.
    /// [default: 100, the paper's n_max]
    pub n_max: u64,
    /// The fewest steps of a visit to a task. [default: 1 000]
    pub min_steps: u64,
    /// The most steps of a visit to a task. [default: 50 000]
    pub visit_cap: u64,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        CurriculumConfig {
            p_succ: None,
            n_max: 100,
            min_steps: 1_000,
            visit_cap: 50_000,
        }
    }
}

/// Tasks that join a run after `step` training steps (`[[train.arrivals]]` in a
/// run's configuration):
///
/// ```toml
/// [[train.arrivals]]
/// step = 20000
/// tasks = "interleaving"            # a built-in set or a task file
///
/// [[train.arrivals]]
/// step = 50000
/// tasks = ["F (got_wood & F used_factory)  # wood-factory"]   # or formulas
/// ```
///
/// The new tasks are appended to the curriculum's order (after the tasks already
/// there; the task being practised stays), the run's automaton is rebuilt over all
/// tasks present, sub-tasks it already had keep their Q-functions and the new ones
/// start fresh (as a warm start does), and every test after step `step` covers
/// them. The episode under way at `step` ends there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arrival {
    /// The training step after which the tasks arrive.
    pub step: u64,
    /// The tasks.
    pub tasks: Tasks,
}

/// The tasks of a run or of an [`Arrival`]: a task set by name or file, or
/// formulas inline. In a file, a string or a list of strings.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Tasks {
    /// A built-in task set (`sequence`, …) or a task file.
    Set(String),
    /// Formulas, one task each, in a task file's syntax (a `# name` comment
    /// allowed).
    Formulas(Vec<String>),
}

impl<'de> Deserialize<'de> for Tasks {
    /// A string (or an integer: a file named so), or a list of formulas.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Tasks, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Either {
            S(String),
            I(i64),
            L(Vec<String>),
        }
        Ok(match Either::deserialize(d) {
            Ok(Either::S(s)) => Tasks::Set(s),
            Ok(Either::I(i)) => Tasks::Set(i.to_string()),
            Ok(Either::L(l)) => Tasks::Formulas(l),
            Err(_) => {
                return Err(serde::de::Error::custom(
                    "expected a task set's name or file, or a list of formulas",
                ))
            }
        })
    }
}

impl Tasks {
    /// Loads the tasks; `what` names them in messages (and names inline formulas):
    /// `tasks` for a run's own, which messages leave unsaid.
    pub fn load(
        &self,
        what: &str,
        vocab: Option<&crate::ltl::Vocab>,
    ) -> anyhow::Result<crate::ltl::TaskSet> {
        self.load_with(what, vocab, crate::ltl::Semantics::Cosafe)
    }

    /// [`Tasks::load`] under `semantics`.
    pub fn load_with(
        &self,
        what: &str,
        vocab: Option<&crate::ltl::Vocab>,
        semantics: crate::ltl::Semantics,
    ) -> anyhow::Result<crate::ltl::TaskSet> {
        use anyhow::Context;
        Ok(match self {
            Tasks::Set(spec) => crate::ltl::TaskSet::load_with(spec, vocab, semantics)
                .with_context(|| {
                    let whose = if what == "tasks" {
                        String::new()
                    } else {
                        format!("{what}: ")
                    };
                    format!("{whose}cannot load tasks `{spec}`")
                })?,
            Tasks::Formulas(fs) => {
                crate::ltl::TaskSet::parse_with(what, &fs.join("\n"), vocab, semantics)?
            }
        })
    }
}

impl std::fmt::Display for Tasks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Tasks::Set(s) => f.write_str(s),
            Tasks::Formulas(fs) => write!(f, "{} formulas", fs.len()),
        }
    }
}

impl From<&str> for Tasks {
    fn from(s: &str) -> Tasks {
        Tasks::Set(s.to_string())
    }
}

impl From<String> for Tasks {
    fn from(s: String) -> Tasks {
        Tasks::Set(s)
    }
}

/// The state of the curriculum.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Curriculum {
    cfg: CurriculumConfig,
    p_succ: f64,
    tasks: usize,
    current: usize,
    visit_steps: u64,
    solved: Vec<u64>,
    episodes: Vec<u64>,
    visits: u64,
}

impl Curriculum {
    /// A curriculum over `tasks` tasks with success threshold `p_succ`, at task 0.
    pub fn new(cfg: CurriculumConfig, tasks: usize, p_succ: f64) -> Curriculum {
        Curriculum {
            cfg,
            p_succ,
            tasks,
            current: 0,
            visit_steps: 0,
            solved: vec![0; tasks],
            episodes: vec![0; tasks],
            visits: 1,
        }
    }

    /// The task being practised.
    pub fn task(&self) -> usize {
        self.current
    }

    /// The steps spent in the current visit.
    pub fn visit_steps(&self) -> u64 {
        self.visit_steps
    }

    /// The number of visits so far, the current one included.
    pub fn visits(&self) -> u64 {
        self.visits
    }

    /// The success rate of task `t` over all its episodes (0 before any).
    pub fn success_rate(&self, t: usize) -> f64 {
        if self.episodes[t] == 0 {
            0.0
        } else {
            self.solved[t] as f64 / self.episodes[t] as f64
        }
    }

    /// The step budget within which an episode counts as solved.
    pub fn n_max(&self) -> u64 {
        self.cfg.n_max
    }

    /// Records an episode of the current task.
    pub fn record_episode(&mut self, solved: bool) {
        self.episodes[self.current] += 1;
        self.solved[self.current] += u64::from(solved);
    }

    /// Appends `n` tasks to the order, with no episodes yet.
    pub fn add_tasks(&mut self, n: usize) {
        self.tasks += n;
        self.solved.resize(self.tasks, 0);
        self.episodes.resize(self.tasks, 0);
    }

    /// Counts one step; returns true when the visit ends (and moves to the next task).
    pub fn step(&mut self) -> bool {
        self.visit_steps += 1;
        let done = self.visit_steps >= self.cfg.visit_cap
            || (self.visit_steps >= self.cfg.min_steps
                && self.success_rate(self.current) > self.p_succ);
        if done {
            self.current = (self.current + 1) % self.tasks;
            self.visit_steps = 0;
            self.visits += 1;
        }
        done
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stays_until_min_steps_and_success_then_moves_on() {
        let cfg = CurriculumConfig {
            min_steps: 10,
            visit_cap: 100,
            ..Default::default()
        };
        let mut c = Curriculum::new(cfg, 3, 0.9);
        c.record_episode(true);
        for _ in 0..9 {
            assert!(!c.step());
        }
        assert!(c.step(), "10 steps and success rate 1.0 > 0.9");
        assert_eq!(c.task(), 1);
        // Task 1 never succeeds: the visit ends at the cap.
        c.record_episode(false);
        for _ in 0..99 {
            assert!(!c.step());
        }
        assert!(c.step());
        assert_eq!(c.task(), 2);
        assert_eq!(c.visits(), 3);
    }

    #[test]
    fn success_rate_must_exceed_the_threshold() {
        let cfg = CurriculumConfig {
            min_steps: 1,
            visit_cap: 1000,
            ..Default::default()
        };
        let mut c = Curriculum::new(cfg, 2, 0.5);
        c.record_episode(true);
        c.record_episode(false);
        assert!(!c.step(), "0.5 does not exceed 0.5");
        c.record_episode(true);
        assert!(c.step());
        // Rates are over all visits of a task: back on task 0 later it keeps them.
        assert_eq!(c.success_rate(0), 2.0 / 3.0);
    }
}
