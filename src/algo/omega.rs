//! LPOPL over tasks that never end (`--semantics ltl`): the sub-tasks are the
//! states of the tasks' limit-deterministic automata ([`TaskLdba`]).
//!
//! - **Sub-tasks.** One member (Q-function) per state of the [`TaskLdba`], where
//!   states equal across tasks are one; every member learns off-policy from every
//!   transition, as LPOPL's co-safe sub-tasks do.
//! - **Reward and discount** (Bozkurt, Wang, Zavlanos and Pajic, ICRA 2020): on an
//!   accepting transition reward `1 − γ_B` and discount `γ_B`
//!   ([`OmegaConfig::accepting_discount`]); elsewhere reward 0 and the run's γ.
//!   [`OmegaConfig::reward_scale`] scales the reward (and every value with it).
//! - **Jumps.** The automaton's jumps are transitions on letters (a state of the
//!   initial part has, on a letter, its progression and one transition per guess),
//!   so a member's target is the best of its transitions on the label
//!   ([`Successors::omega`]), and the agent takes that best one
//!   ([`best_edge`]; ties: the one that stays in the initial part) — the
//!   choice needs no Q-entries of its own.
//! - **Episodes** end at [`OmegaConfig::episode_steps`] (a truncation: the targets
//!   bootstrap throughout), or where the task is lost (no transition: nothing
//!   accepting can follow).
//!
//! [`train_omega`] is the loop; its tests are the caller's (`on_test`), which
//! evaluates the greedy policy exactly (`crate::eval::omega`).

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::Env;
use crate::learn::{Member, Obs, QFunctions, Successors};
use crate::ltl::{Label, LdbaEdge, TaskLdba};

use super::training::{env_error, observe};
use super::{Mode, TrainConfig};

/// Settings of learning tasks that never end (`[omega]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OmegaConfig {
    /// The discount γ_B of an accepting transition, whose reward is `1 − γ_B`.
    /// [default: 0.99]
    pub accepting_discount: f64,
    /// The most steps of a training episode (a truncation, not an end).
    /// [default: 1 000]
    pub episode_steps: u64,
    /// The steps H over which the tests count accepting transitions.
    /// [default: 1 000]
    pub horizon: u64,
    /// A scale of the reward of an accepting transition: it is
    /// `reward_scale · (1 − γ_B)`, and every value scales with it (the greedy
    /// policy stays); `1 / (1 − γ_B)` makes it 1. [default: 1]
    pub reward_scale: f64,
}

impl Default for OmegaConfig {
    fn default() -> Self {
        OmegaConfig {
            accepting_discount: 0.99,
            episode_steps: 1_000,
            horizon: 1_000,
            reward_scale: 1.0,
        }
    }
}

impl OmegaConfig {
    /// The reward of an accepting transition, `reward_scale · (1 − γ_B)`.
    pub fn accepting_reward(&self) -> f32 {
        let gamma_b = self.accepting_discount as f32;
        (1.0 - gamma_b) * self.reward_scale as f32
    }
}

/// The members of LPOPL over `ldba`: one per state, with its transitions, under
/// the discount and reward of `omega`.
pub fn omega_successors(ldba: &TaskLdba, omega: &OmegaConfig) -> Successors {
    let gamma_b = omega.accepting_discount as f32;
    Successors::omega(ldba.num_states(), ldba.classes().len(), gamma_b, |m, c| {
        ldba.successors(m, c)
            .iter()
            .map(|e| (e.to, e.accepting))
            .collect()
    })
    .with_accepting_reward(omega.accepting_reward())
}

/// How a transition is worth: discount `gamma` and no reward, or, accepting,
/// discount `gamma_b` and reward `reward`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Discounts {
    /// The discount of a transition that does not accept (the run's γ).
    pub gamma: f32,
    /// The discount γ_B of an accepting transition.
    pub gamma_b: f32,
    /// The reward of an accepting transition.
    pub reward: f32,
}

impl Discounts {
    /// Bozkurt et al.'s: reward `1 − gamma_b` on an accepting transition.
    pub fn new(gamma: f32, gamma_b: f32) -> Discounts {
        Discounts {
            gamma,
            gamma_b,
            reward: 1.0 - gamma_b,
        }
    }
}

/// The transition of `edges` the greedy policy takes, `value(u)` being state
/// `u`'s value at the world state reached: the one whose reward plus discounted
/// value is the largest; on a tie, one into a state outside the accepting part
/// (the progression: do not jump yet), else the first. None if there is none.
pub fn best_edge(
    edges: &[LdbaEdge],
    ldba: &TaskLdba,
    d: Discounts,
    mut value: impl FnMut(usize) -> f32,
) -> Option<LdbaEdge> {
    let mut best: Option<(LdbaEdge, f32)> = None;
    for &e in edges {
        let v = value(e.to);
        let t = if e.accepting {
            d.reward + d.gamma_b * v
        } else {
            d.gamma * v
        };
        let better = match best {
            None => true,
            Some((b, bt)) => {
                t > bt || t == bt && ldba.in_accepting_part(b.to) && !ldba.in_accepting_part(e.to)
            }
        };
        if better {
            best = Some((e, t));
        }
    }
    best.map(|(e, _)| e)
}

/// LPOPL's agent over a [`TaskLdba`]: the learner of its members, ε-greedy
/// actions, greedy transitions.
pub struct OmegaAgent<Q> {
    /// The learner; member `u` is state `u` of the automaton.
    pub q: Q,
    /// The automaton of the tasks.
    pub ldba: TaskLdba,
    discounts: Discounts,
}

impl<Q: QFunctions> OmegaAgent<Q> {
    /// The agent; `q` must be built with [`omega_successors`] of `ldba`.
    pub fn new(q: Q, ldba: TaskLdba, gamma: f32) -> OmegaAgent<Q> {
        let succ = q.successors();
        let (gamma_b, reward) = succ
            .accepting_discount()
            .zip(succ.accepting_reward())
            .expect("a learner built with omega_successors");
        OmegaAgent {
            q,
            ldba,
            discounts: Discounts {
                gamma,
                gamma_b,
                reward,
            },
        }
    }

    /// How the agent's transitions are worth.
    pub fn discounts(&self) -> Discounts {
        self.discounts
    }

    /// State `u`'s value at `obs`: its best action value.
    pub fn value(&mut self, u: usize, obs: &Obs<'_>) -> f32 {
        let v = self.q.values(Member(u), obs);
        v.iter().copied().fold(f32::NEG_INFINITY, f32::max)
    }

    /// The transition the greedy policy takes from the states `from` on the label
    /// of `obs` (the world state reached), if any.
    pub fn next(&mut self, from: &[usize], obs: &Obs<'_>) -> Option<LdbaEdge> {
        let class = self.ldba.class_of(obs.label)?;
        let edges: Vec<LdbaEdge> = from
            .iter()
            .flat_map(|&u| self.ldba.successors(u, class).iter().copied())
            .collect();
        let (ldba, q) = (&self.ldba, &mut self.q);
        best_edge(&edges, ldba, self.discounts, |u| {
            let v = q.values(Member(u), obs);
            v.iter().copied().fold(f32::NEG_INFINITY, f32::max)
        })
    }

    /// The action in state `u` at `obs`: greedy (ties: the first) in a test,
    /// ε-greedy (ties at random) in training.
    pub fn act(&mut self, u: usize, obs: &Obs<'_>, mode: Mode<'_>) -> usize {
        match mode {
            Mode::Test => self.q.greedy(Member(u), obs, None),
            Mode::Train { epsilon, rng } => {
                if rng.random::<f64>() < epsilon {
                    rng.random_range(0..self.q.num_actions())
                } else {
                    let r = rng.random::<f32>();
                    self.q.greedy(Member(u), obs, Some(r))
                }
            }
        }
    }
}

/// What [`train_omega`] reports.
#[derive(Clone, Debug, PartialEq)]
pub struct OmegaStats {
    /// Training steps taken.
    pub steps: u64,
    /// Episodes started.
    pub episodes: u64,
    /// Seconds spent training, tests excluded.
    pub train_seconds: f64,
    /// Seconds spent testing.
    pub test_seconds: f64,
}

/// Trains `agent` in `env` for `cfg.steps` steps: episodes of the tasks in turn,
/// each from the environment's start, ε-greedy over `cfg.epsilon` (counted over
/// the whole run), every member learning from every transition. Every
/// `cfg.test_every` steps `on_test(step, agent)` runs (its time is counted apart).
///
/// # Errors
/// The environment's, and `on_test`'s.
pub fn train_omega<E: Env<Action = usize>, Q: QFunctions>(
    env: &mut E,
    agent: &mut OmegaAgent<Q>,
    cfg: &TrainConfig,
    omega: &OmegaConfig,
    mut on_test: impl FnMut(u64, &mut OmegaAgent<Q>) -> anyhow::Result<()>,
) -> anyhow::Result<OmegaStats> {
    let started = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let want = agent.q.needs_features();
    let (mut f, mut f2) = (Vec::new(), Vec::new());
    let mut stats = OmegaStats {
        steps: 0,
        episodes: 0,
        train_seconds: 0.0,
        test_seconds: 0.0,
    };
    let n = agent.ldba.tasks().len() as u64;
    while stats.steps < cfg.steps {
        let task = (stats.episodes % n) as usize;
        stats.episodes += 1;
        env.reset(rng.random());
        env_error(env)?;
        let start = agent.ldba.tasks()[task].clone();
        let mut u = match agent.next(&start, &observe(env, want, &mut f)) {
            Some(e) => e.to,
            None => {
                // Lost at the start: nothing to learn; the step is counted.
                stats.steps += 1;
                continue;
            }
        };
        for _ in 0..omega.episode_steps {
            let epsilon = cfg.epsilon.at(stats.steps);
            let obs = observe(env, want, &mut f);
            let mode = Mode::Train {
                epsilon,
                rng: &mut rng,
            };
            let action = agent.act(u, &obs, mode);
            env.step(&action);
            env_error(env)?;
            let obs2 = observe(env, want, &mut f2);
            let next = agent.next(&[u], &obs2);
            if let Some(class) = agent.ldba.class_of(obs2.label) {
                agent.q.record(&obs, action, &obs2, class as u32, Member(u));
                agent.q.update(Member(u));
            }
            stats.steps += 1;
            if stats.steps.is_multiple_of(cfg.test_every) {
                let t0 = Instant::now();
                on_test(stats.steps, agent)?;
                stats.test_seconds += t0.elapsed().as_secs_f64();
            }
            match next {
                Some(e) if stats.steps < cfg.steps => u = e.to,
                _ => break,
            }
        }
    }
    stats.train_seconds = started.elapsed().as_secs_f64() - stats.test_seconds;
    Ok(stats)
}

/// The greedy policy of an agent as tables over (automaton state, world state),
/// for an exact evaluation: `action[u * states + s]` and `value[u * states + s]`.
#[derive(Clone, Debug)]
pub struct GreedyTable {
    /// The number of world states.
    pub states: usize,
    /// The greedy action (ties: the first).
    pub action: Vec<u8>,
    /// The best action value.
    pub value: Vec<f32>,
    /// How the transitions are worth, as they are chosen.
    pub discounts: Discounts,
}

impl<Q: QFunctions> OmegaAgent<Q> {
    /// The greedy policy over `states` world states; `observe(s, features)` is
    /// the label of world state `s` (and writes its features, if the learner
    /// needs them).
    pub fn greedy_table(
        &mut self,
        states: usize,
        mut observe: impl FnMut(usize, &mut Vec<f32>) -> Label,
    ) -> GreedyTable {
        let k = self.ldba.num_states();
        let mut action = vec![0u8; k * states];
        let mut value = vec![0f32; k * states];
        let mut features = Vec::new();
        for s in 0..states {
            let label = observe(s, &mut features);
            let obs = Obs {
                state: s,
                label,
                features: &features,
            };
            for u in 0..k {
                action[u * states + s] = self.q.greedy(Member(u), &obs, None) as u8;
                value[u * states + s] = self.value(u, &obs);
            }
        }
        GreedyTable {
            states,
            action,
            value,
            discounts: self.discounts,
        }
    }
}
