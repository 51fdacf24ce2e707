//! LPOPL and SAC-L for continuous actions: agents over SAC members
//! ([`crate::learn::sac`]), acting with the current sub-task's actor (a sample in
//! training, the mean's tanh in tests) and scaling its action from [−1, 1]^d to
//! the environment's bounds.
//!
//! - **LPOPL**: one member per sub-task, one bank, one replay buffer; every member
//!   learns from every transition, each against its own successor's soft value.
//! - **SAC-L**: the analogue of DQN-L. Per task one actor-critic whose input is the
//!   features and a one-hot of the task's automaton state (its product MDP), with
//!   its own replay buffer of that task's transitions only; the target of a
//!   transition reads the same networks at s′ in the next automaton state.

use crate::learn::sac::{SacConfig, SacLearner};
use crate::learn::{Next, Obs, Successors};
use crate::ltl::{Automaton, StateId};

use super::flat::{lpopl_successors, subtask_member, Product};
use super::{Agent, Mode};

/// The class codes of a SAC-L transition: the task became true, false, or goes on.
/// The file LPOPL-SAC's weights are written to in a saved run.
const WEIGHTS_FILE: &str = "weights.safetensors";
const SAT: u32 = 0;
const FAIL: u32 = 1;
const ON: u32 = 2;

enum Kind {
    Lpopl(Box<SacLearner>),
    /// Per task: its learner and each automaton state's one-hot position.
    SacL(Vec<(SacLearner, Vec<Option<usize>>)>),
}

/// An agent over SAC members: LPOPL or SAC-L.
pub struct SacAgent {
    kind: Kind,
    low: Vec<f32>,
    high: Vec<f32>,
    divisor: f32,
    /// Scaled inputs of s and s′, the policy's action in [−1, 1]^d.
    x: Vec<f32>,
    x2: Vec<f32>,
    unit: Vec<f32>,
}

fn scale_features(features: &[f32], divisor: f32, out: &mut Vec<f32>) {
    out.clear();
    out.extend(features.iter().map(|&f| f / divisor));
}

impl SacAgent {
    /// LPOPL over the sub-tasks of `automaton`, with `n` features divided by
    /// `divisor` and actions in the box `[low, high]`.
    ///
    /// # Errors
    /// Settings the bank refuses.
    pub fn lpopl(
        cfg: &SacConfig,
        automaton: &Automaton,
        n: usize,
        (low, high): (Vec<f32>, Vec<f32>),
        seed: u64,
    ) -> Result<SacAgent, String> {
        let learner = SacLearner::new(cfg, lpopl_successors(automaton), n, low.len(), seed)?;
        Ok(SacAgent::with(
            Kind::Lpopl(Box::new(learner)),
            low,
            high,
            cfg.feature_divisor,
        ))
    }

    /// SAC-L over the tasks of `automaton`.
    ///
    /// # Errors
    /// Settings the bank refuses.
    pub fn sac_l(
        cfg: &SacConfig,
        automaton: &Automaton,
        n: usize,
        (low, high): (Vec<f32>, Vec<f32>),
        seed: u64,
    ) -> Result<SacAgent, String> {
        let product = Product::new(automaton);
        let one = Successors::from_fn(1, 3, |_, c| match c as u32 {
            SAT => Next::True,
            FAIL => Next::False,
            _ => Next::Member(0),
        });
        let mut tasks = Vec::new();
        for (t, index) in product.index.iter().enumerate() {
            let mut onehot = vec![None; index.len()];
            let mut states = 0;
            for (q, m) in index.iter().enumerate() {
                if m.is_some() {
                    onehot[q] = Some(states);
                    states += 1;
                }
            }
            let learner = SacLearner::new(
                cfg,
                one.clone(),
                n + states,
                low.len(),
                seed.wrapping_add(t as u64),
            )?;
            tasks.push((learner, onehot));
        }
        Ok(SacAgent::with(
            Kind::SacL(tasks),
            low,
            high,
            cfg.feature_divisor,
        ))
    }

    fn with(kind: Kind, low: Vec<f32>, high: Vec<f32>, divisor: f32) -> SacAgent {
        let d = low.len();
        SacAgent {
            kind,
            low,
            high,
            divisor,
            x: Vec::new(),
            x2: Vec::new(),
            unit: vec![0.0; d],
        }
    }

    /// The input of `task` in state `q` at `features` into `out`.
    fn input(&self, task: usize, q: StateId, features: &[f32], out: &mut Vec<f32>) {
        scale_features(features, self.divisor, out);
        if let Kind::SacL(tasks) = &self.kind {
            let onehot = &tasks[task].1;
            let states = onehot.iter().flatten().count();
            let at = out.len();
            out.resize(at + states, 0.0);
            if let Some(i) = onehot.get(q).copied().flatten() {
                out[at + i] = 1.0;
            }
        }
    }

    fn learner(&mut self, task: usize) -> &mut SacLearner {
        match &mut self.kind {
            Kind::Lpopl(l) => l,
            Kind::SacL(tasks) => &mut tasks[task].0,
        }
    }

    fn member(&self, q: StateId) -> usize {
        match self.kind {
            Kind::Lpopl(_) => subtask_member(q),
            Kind::SacL(_) => 0,
        }
    }
}

impl Agent<Vec<f32>> for SacAgent {
    fn needs_features(&self) -> bool {
        true
    }

    fn begin(&mut self, _task: usize, _q: StateId, _obs: &Obs<'_>, _test: bool) {}

    fn act(
        &mut self,
        task: usize,
        q: StateId,
        obs: &Obs<'_>,
        mode: Mode<'_>,
        action: &mut Vec<f32>,
    ) {
        let mut x = std::mem::take(&mut self.x);
        let mut unit = std::mem::take(&mut self.unit);
        self.input(task, q, obs.features, &mut x);
        let m = self.member(q);
        let rng = match mode {
            Mode::Train { rng, .. } => Some(rng),
            Mode::Test => None,
        };
        self.learner(task).act(m, &x, rng, &mut unit);
        action.clear();
        action.extend(
            unit.iter()
                .zip(self.low.iter().zip(&self.high))
                .map(|(&u, (&l, &h))| (l + (u + 1.0) * 0.5 * (h - l)).clamp(l, h)),
        );
        self.x = x;
        self.unit = unit;
    }

    fn record(
        &mut self,
        task: usize,
        q: StateId,
        obs: &Obs<'_>,
        action: &Vec<f32>,
        obs2: &Obs<'_>,
        class: u32,
        q2: StateId,
    ) {
        let mut x = std::mem::take(&mut self.x);
        let mut x2 = std::mem::take(&mut self.x2);
        let mut unit = std::mem::take(&mut self.unit);
        self.input(task, q, obs.features, &mut x);
        // The policy's action in [−1, 1]^d, as the critics read it.
        unit.clear();
        unit.extend(
            action
                .iter()
                .zip(self.low.iter().zip(&self.high))
                .map(|(&a, (&l, &h))| (2.0 * (a - l) / (h - l) - 1.0).clamp(-1.0, 1.0)),
        );
        let code = match &self.kind {
            Kind::Lpopl(_) => {
                scale_features(obs2.features, self.divisor, &mut x2);
                Some(class)
            }
            Kind::SacL(_) => {
                self.input(task, q2, obs2.features, &mut x2);
                match q2 {
                    Automaton::TRUE => Some(SAT),
                    Automaton::FALSE => Some(FAIL),
                    _ => Some(ON),
                }
            }
        };
        // A label outside the automaton's alphabet falsifies every sub-task: LPOPL
        // has no class for it, so it records nothing (as DQN's buffer keeps only
        // classes of the alphabet).
        if let Some(c) = code.filter(|&c| c != super::NO_CLASS) {
            self.learner(task).record(&x, &unit, &x2, c);
        }
        self.x = x;
        self.x2 = x2;
        self.unit = unit;
    }

    fn update(&mut self, _task: usize, _q: StateId) {}

    fn num_members(&self) -> usize {
        match &self.kind {
            Kind::Lpopl(l) => l.bank().k(),
            Kind::SacL(tasks) => tasks.len(),
        }
    }

    fn save(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        match &self.kind {
            Kind::Lpopl(l) => l.save(w),
            Kind::SacL(tasks) => tasks.iter().try_for_each(|(l, _)| l.save(w)),
        }
    }

    fn load(&mut self, r: &mut dyn std::io::Read) -> std::io::Result<()> {
        match &mut self.kind {
            Kind::Lpopl(l) => l.load(r),
            Kind::SacL(tasks) => tasks.iter_mut().try_for_each(|(l, _)| l.load(r)),
        }
    }

    /// LPOPL-SAC's bank, as `weights.safetensors`
    /// ([`SacBank::export_weights`](crate::learn::sac::SacBank::export_weights));
    /// SAC-L writes none.
    fn export_weights(&self, dir: &std::path::Path) -> std::io::Result<()> {
        match &self.kind {
            Kind::Lpopl(l) => l.bank().export_weights(&dir.join(WEIGHTS_FILE)),
            Kind::SacL(_) => Ok(()),
        }
    }

    fn import_weights(&mut self, dir: &std::path::Path) -> std::io::Result<()> {
        match &mut self.kind {
            Kind::Lpopl(l) => l.bank_mut().import_weights(&dir.join(WEIGHTS_FILE)),
            Kind::SacL(_) => Err(std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "a SAC-L run is read back from its full state (agent.bin) only",
            )),
        }
    }
}
